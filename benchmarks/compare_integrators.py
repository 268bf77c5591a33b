"""Run a config with ``simulation.*`` overrides and compare its metrics with a reference
run folder (docs/arms.md, "Accuracy and cost, measured").

    python benchmarks/compare_integrators.py configs/panda_wall.yaml /tmp/panda_imex \\
        runs/panda_wall integrator=imex
    python benchmarks/compare_integrators.py configs/paper.yaml /tmp/paper_fine \\
        runs/paper integration_step=0.0001

The last arguments are ``key=value`` overrides of the ``simulation`` section; the
reference is a folder written by ``hic-run`` (``-`` for none). Prints each case's
SSEs, their change against the reference in %, the event counts and the wall time.
"""

import json
import pathlib
import subprocess
import sys
import time

import yaml


def main(argv: list[str]) -> None:
    cfg_path, out, ref = argv[:3]
    over = dict(a.split("=", 1) for a in argv[3:])
    cfg = yaml.safe_load(open(cfg_path))
    for k, v in over.items():
        cfg["simulation"][k] = yaml.safe_load(v)
    base = pathlib.Path(cfg_path).resolve().parent
    urdf = cfg["robot"]["urdf"]
    if "://" not in urdf and not pathlib.Path(urdf).is_absolute():
        cfg["robot"]["urdf"] = str(base / urdf)
    p = pathlib.Path(out + ".yaml")
    p.write_text(yaml.safe_dump(cfg))
    t0 = time.time()
    r = subprocess.run(["hic-run", str(p), "--out", out, "--force", "--no-figures"],
                       capture_output=True, text=True)
    elapsed = time.time() - t0
    if r.returncode:
        sys.exit(r.stderr)
    m = json.load(open(out + "/metrics.json"))["cases"]
    mr = json.load(open(ref + "/metrics.json"))["cases"] if ref != "-" else None
    print(f"{cfg_path} {over} wall {elapsed:.1f} s")
    for c in m:
        row = []
        for k in ("sse_pos", "sse_vel", "sse_fe", "sse_rot"):
            if k in m[c]:
                s = f"{k}={m[c][k]:.6g}"
                if mr:
                    s += f" ({100 * (m[c][k] / mr[c][k] - 1):+.3f}%)"
                row.append(s)
        print(" ", c, " ".join(row), "events", m[c].get("event_counts"))


if __name__ == "__main__":
    main(sys.argv[1:])
