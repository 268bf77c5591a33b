"""Summarize a py-spy raw (collapsed-stack) profile of benchmarks/profile_target.py.

    python benchmarks/spy_summary.py prof.txt [--top N]

Only samples inside ``closed_loop`` count. Four views, each as a share of
those samples:

* by function of this package: the deepest ``hybrid_impedance`` frame of each
  sample, so a function's share is its own time plus that of the Pinocchio
  and numpy code it calls (but not of the package's functions it calls);
* by line of this package: the same, the deepest ``hybrid_impedance`` frame of each
  sample, so a line's share includes the Pinocchio and numpy code it calls;
* by callee: the first frame below that line (the Pinocchio call, numpy
  function or Python helper where the time goes);
* by leaf: where the CPU was (native frames included).
"""

from __future__ import annotations

import argparse
import re
from collections import Counter

_FRAME = re.compile(r"^(?P<func>.*?) \((?P<file>[^()]*?)(?::(?P<line>\d+))?\)$")


def parse(path: str, marker: str = "closed_loop"):
    for raw in open(path):
        raw = raw.rstrip("\n")
        if not raw:
            continue
        stack, _, count = raw.rpartition(" ")
        frames = stack.split(";")
        if not any(f.startswith(marker + " ") for f in frames):
            continue
        yield frames, int(count)


def short(frame: str) -> str:
    m = _FRAME.match(frame)
    if not m:
        return frame
    file = m["file"].split("/")[-1]
    return f"{m['func']} ({file}{':' + m['line'] if m['line'] else ''})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("profile")
    ap.add_argument("--top", type=int, default=12)
    args = ap.parse_args()
    by_func, by_line, by_callee, by_leaf = Counter(), Counter(), Counter(), Counter()
    total = 0
    for frames, n in parse(args.profile):
        total += n
        idx = max(i for i, f in enumerate(frames) if "hybrid_impedance/" in f
                  or f.startswith("closed_loop "))
        by_line[short(frames[idx])] += n
        m = _FRAME.match(frames[idx])
        by_func[f"{m['func']} ({m['file'].split('/')[-1]})" if m else frames[idx]] += n
        by_callee[short(frames[idx + 1]) if idx + 1 < len(frames) else "(own code)"] += n
        by_leaf[short(frames[-1])] += n
    print(f"{total} samples in closed_loop")
    for title, c in (("by function of hybrid_impedance (own + non-package callees)", by_func),
                     ("by line of hybrid_impedance (incl. callees)", by_line),
                     ("by callee of that line", by_callee), ("by leaf frame", by_leaf)):
        print(f"\n{title}:")
        for k, v in c.most_common(args.top):
            print(f"  {100 * v / total:5.1f}%  {k}")


if __name__ == "__main__":
    main()
