"""A starter config's uncompensated case at the 1 ms ``imex`` step and, if asked,
explicit RK4 at 1/SUBSTEPS ms (docs/arms.md, "The new arms at the old and the new step").

    hic-init z1_description/urdf/z1.urdf --tool gripperStator --lock jointGripper \\
        --surface wall --duration 1 --out z1.yaml
    python benchmarks/new_arm_steps.py z1.yaml 72 0.3

SUBSTEPS is 1 ms over the step the check reports for explicit RK4; the last argument
the simulated time, s. Prints the wall time and the SSEs of each run.
"""

import json
import subprocess
import sys
import time

import yaml


def main(argv: list[str]) -> None:
    f, sub, dur = argv[0], int(argv[1]), float(argv[2])
    raw = yaml.safe_load(open(f))
    raw["simulation"]["duration"] = dur
    raw["cases"] = {"without_nn": {}}
    runs = [("imex", "imex", None)] + ([("rk4_old", "rk4", 1e-3 / sub)] if sub > 1 else [])
    for name, integ, h in runs:
        raw["simulation"]["integrator"] = integ
        if h:
            raw["simulation"]["integration_step"] = h
        p = f"{f[:-5]}_{name}_{dur}.yaml"
        open(p, "w").write(yaml.safe_dump(raw))
        t0 = time.time()
        r = subprocess.run(["hic-run", p, "--out", p[:-5], "--force", "--no-figures"],
                           capture_output=True, text=True)
        if r.returncode:
            print(f, name, r.stderr[-300:])
            continue
        m = json.load(open(p[:-5] + "/metrics.json"))["cases"]["without_nn"]
        keys = ("sse_pos", "sse_vel", "sse_fe", "sse_rot")
        print(f, name, f"h={h}", f"{time.time() - t0:.1f} s", {k: m[k] for k in keys if k in m})


if __name__ == "__main__":
    main(sys.argv[1:])
