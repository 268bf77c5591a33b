"""What a built wheel must hold: ``python tests/check_wheel.py dist/hybrid_impedance-*.whl``.

Every module of the source tree's packages (a subpackage missing from
pyproject.toml's list is missing here), every YAML file beside the code (the
benchmark's frozen gains), every shipped config and the paper's
URDF byte for byte under ``hybrid_impedance/_data/``, the version of
``hybrid_impedance.__version__`` (written in ``_version.py``); and nothing else
at the top level (no tests/, runs/, benchmarks/, docs/), no compiled files. Prints
each problem and exits 1, or prints a summary and exits 0. tests/test_release.py and .ci/run use it.
"""

from __future__ import annotations

import ast
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hybrid_impedance"
DATA = {"configs": "*.yaml", "urdf": "*.urdf"}  # repository folder -> the files it ships


def source_version() -> str:
    """``__version__`` as written in hybrid_impedance/_version.py (without importing it)."""
    tree = ast.parse((PACKAGE / "_version.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] \
                == ["__version__"]:
            return str(ast.literal_eval(node.value))
    raise ValueError("no __version__ in hybrid_impedance/_version.py")


def expected_files() -> dict[str, Path]:
    """Each file the wheel must hold (its name there) and its source in the repository."""
    files = {}
    for init in PACKAGE.rglob("__init__.py"):  # the packages, wherever they are nested
        for module in init.parent.glob("*.py"):
            files[module.relative_to(ROOT).as_posix()] = module
    for data in PACKAGE.rglob("*.yaml"):  # package data beside the code (studies/bench/gains.yaml)
        files[data.relative_to(ROOT).as_posix()] = data
    for folder, pattern in DATA.items():
        for f in (ROOT / folder).glob(pattern):
            files[f"hybrid_impedance/_data/{folder}/{f.name}"] = f
    return files


def problems(wheel: Path) -> list[str]:
    """What is wrong with the wheel, one line each; empty when it is right."""
    out = []
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for name, src in sorted(expected_files().items()):
            if name not in names:
                out.append(f"missing: {name}")
            elif z.read(name) != src.read_bytes():
                out.append(f"differs from {src.relative_to(ROOT)}: {name}")
        dist_info = f"hybrid_impedance-{source_version()}.dist-info"
        for name in sorted(names):
            top = name.split("/", 1)[0]
            if top not in ("hybrid_impedance", dist_info):
                out.append(f"unexpected top-level entry: {name}")
            elif "__pycache__/" in name or name.endswith((".pyc", ".so")):
                out.append(f"compiled file: {name}")
        meta = z.read(f"{dist_info}/METADATA").decode() if f"{dist_info}/METADATA" in names \
            else ""
        if f"\nVersion: {source_version()}\n" not in meta:
            out.append(f"METADATA does not say Version: {source_version()}")
    return out


def main(argv: list[str]) -> int:
    """Check each wheel named; the exit code."""
    if not argv:
        print("usage: python tests/check_wheel.py WHEEL...", file=sys.stderr)
        return 2
    bad = 0
    for arg in argv:
        found = problems(Path(arg))
        for line in found:
            print(f"{arg}: {line}", file=sys.stderr)
        if not found:
            n = len(expected_files())
            print(f"{arg}: ok ({n} files: the package's modules, the shipped configs and URDF; "
                  f"version {source_version()}; nothing else)")
        bad += bool(found)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
