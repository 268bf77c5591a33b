"""Summary figure and table of ``hic-sweep configs/sweep_sensing.yaml`` (docs/beyond.md).

    python benchmarks/sweep_sensing_summary.py runs/sweep_sensing/results.csv \
        --figure docs/figures/sweep_sensing.png

prints the Markdown table of SSE(f_e) without and with the network, and the
ratio, per encoder resolution, F/T noise and estimator, and draws the ratio
against the F/T noise (one panel per encoder resolution, a line per estimator).
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict

ESTIMATORS = ["ideal", "finite_difference", "filtered", "kalman"]


def load(path: str) -> dict:
    """{(counts, noise, estimator): {case: row}} of the rows that completed."""
    out: dict = defaultdict(dict)
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            key = (int(row["counts_per_rev"]), float(row["ft_noise"]), row["estimator"])
            out[key][row["case"]] = row
    return out


def _sse(row: dict | None) -> float:
    if row is None or row.get("status") != "ok" or row.get("completed") not in ("True", "true"):
        return float("nan")
    return float(row["sse_fe"])


def table(data: dict) -> str:
    counts = sorted({k[0] for k in data})
    noises = sorted({k[1] for k in data})
    head = "| counts/rev | F/T σ, N | SSE(f_e) without NN, N² | " + " | ".join(
        f"with NN, {e} (ratio)" for e in ESTIMATORS) + " |"
    lines = [head, "|" + "---:|" * (3 + len(ESTIMATORS))]
    for c in counts:
        for n in noises:
            base = _sse(data.get((c, n, "ideal"), {}).get("without_nn"))
            cells = []
            for e in ESTIMATORS:
                r = data.get((c, n, e), {})
                w, wo = _sse(r.get("with_nn")), _sse(r.get("without_nn"))
                cells.append(f"{w:.3g} ({wo / w:.3g}×)")
            lines.append(f"| 2^{c.bit_length() - 1} | {n:g} | {base:.3g} | " + " | ".join(cells)
                         + " |")
    return "\n".join(lines)


def figure(data: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = sorted({k[0] for k in data})
    noises = sorted({k[1] for k in data})
    fig, axes = plt.subplots(1, len(counts), figsize=(4.2 * len(counts), 3.6), sharey=True)
    for ax, c in zip(axes, counts):
        for e in ESTIMATORS:
            ratio = [_sse(data.get((c, n, e), {}).get("without_nn"))
                     / _sse(data.get((c, n, e), {}).get("with_nn")) for n in noises]
            ax.plot(noises, ratio, marker="o", label=e)
        ax.axhline(10.0, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"encoder 2^{c.bit_length() - 1} counts/rev")
        ax.set_xlabel("F/T noise σ, N")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("SSE(f_e) without NN / with NN")
    axes[-1].legend(title="ε estimator", fontsize=8)
    fig.suptitle("The network's gain on the paper's task under real sensing (dashed: 10×)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results")
    p.add_argument("--figure")
    a = p.parse_args()
    data = load(a.results)
    print(table(data))
    if a.figure:
        figure(data, a.figure)


if __name__ == "__main__":
    main()
