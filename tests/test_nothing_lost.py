"""Nothing lost: interrupted or failed runs never damage a previous result or leave
a truncated file under a final name; --force; bit-identical reruns; provenance."""

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio
import pytest
import yaml

import hybrid_impedance
from hybrid_impedance.cli import main
from hybrid_impedance.experiment import run_folder as results
from hybrid_impedance.experiment.run_folder import recover_dir, replace_dir
from hybrid_impedance.files import atomic_write
from hybrid_impedance.schema.config import load_config

from .conftest import PAPER, PUMA, ROOT


def write_config(path: Path, duration: float | None = 0.3, **top) -> Path:
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    if duration is not None:  # the first part of the paper's run
        cfg["simulation"]["duration"] = duration
    cfg.update(top)
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def snapshot(folder: Path) -> dict:
    """Every file under a folder and its bytes' hash."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture()
def previous(tmp_path):
    """A complete earlier run in tmp/run, and a config that differs from it."""
    out = tmp_path / "run"
    assert main([str(write_config(tmp_path / "old.yaml", 0.2)), "--out", str(out),
                 "--no-figures"]) == 0
    return out, snapshot(out), write_config(tmp_path / "new.yaml", 0.3)


def assert_untouched(out: Path, before: dict):
    assert snapshot(out) == before
    assert not (out / "PARTIAL").exists()
    json.loads((out / "metrics.json").read_text())


def assert_marked_partial(out: Path):
    partial = out.with_name(f"{out.name}.partial")
    assert (partial / "PARTIAL").is_file()
    # what is there is whole: no file half written under its final name
    for p in partial.iterdir():
        if p.suffix == ".json":
            json.loads(p.read_text())


# -- interruptions in-process --------------------------------------------------------

def test_ctrl_c_mid_run_keeps_the_previous_result(previous, monkeypatch, capsys):
    out, before, new = previous
    calls = {"n": 0}
    real = results.write_case_csv

    def interrupted(path, r):  # Ctrl-C while the second case's log is being written
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        real(path, r)

    monkeypatch.setattr(results, "write_case_csv", interrupted)
    assert main([str(new), "--out", str(out), "--force", "--no-figures"]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err and "unchanged" in err
    assert "Traceback" not in err
    assert_untouched(out, before)
    assert_marked_partial(out)
    # the next run cleans the partial folder up and completes
    monkeypatch.undo()
    assert main([str(new), "--out", str(out), "--force", "--no-figures"]) == 0
    assert not out.with_name("run.partial").exists() and snapshot(out) != before


def test_disk_full_while_writing_is_one_line_and_keeps_the_previous_result(
        previous, monkeypatch, capsys):
    out, before, new = previous

    def full(path, *a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(results, "write_metrics", full)
    assert main([str(new), "--out", str(out), "--force", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the run folder" in err
    assert "No space left on device" in err
    assert_untouched(out, before)
    assert_marked_partial(out)


def test_interrupt_before_anything_is_written(tmp_path, monkeypatch, capsys):
    def interrupted(path):
        raise KeyboardInterrupt

    monkeypatch.setattr("hybrid_impedance.schema.config.load_config", interrupted)
    assert main([str(write_config(tmp_path / "c.yaml")), "--out", str(tmp_path / "r")]) == 130
    assert "no run folder was changed" in capsys.readouterr().err
    assert not any(tmp_path.glob("r*"))


def test_atomic_write_interrupted_mid_file_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    target.write_text('{"old": true}\n')

    def fsync_dies(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", fsync_dies)
    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, '{"new": true, "big": "' + "x" * 100000 + '"}\n')
    assert target.read_text() == '{"old": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]  # no temp file left


def test_replace_dir_swaps_and_recovers(tmp_path, monkeypatch):
    new, target = tmp_path / "x.partial", tmp_path / "x"
    for d, tag in ((new, "new"), (target, "old")):
        d.mkdir()
        (d / "metrics.json").write_text(tag)
    replace_dir(new, target)
    assert (target / "metrics.json").read_text() == "new" and not new.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"]
    # Without an atomic exchange the old folder is moved aside first; a crash
    # between the two renames leaves it as x.old, which the next run restores.
    new.mkdir()
    (new / "metrics.json").write_text("newer")
    monkeypatch.setattr(results, "_exchange", lambda a, b: False)
    real = os.rename
    calls = {"n": 0}

    def crash_on_second(a, b):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        real(a, b)

    monkeypatch.setattr(os, "rename", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        replace_dir(new, target)
    monkeypatch.setattr(os, "rename", real)
    assert not target.exists() and (tmp_path / "x.old" / "metrics.json").read_text() == "new"
    assert recover_dir(target) and (target / "metrics.json").read_text() == "new"
    assert not recover_dir(target)


def test_a_crash_between_renames_is_restored_by_the_next_run(previous, capsys):
    out, before, new = previous
    out.rename(out.with_name("run.old"))  # what a crash mid-replacement leaves
    assert main([str(new), "--out", str(out), "--no-figures"]) == 2  # still needs --force
    err = capsys.readouterr().err
    assert "restored" in err and "--force" in err
    assert_untouched(out, before)


# -- killed processes --------------------------------------------------------------

def _start(cfg: Path, out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # A shell may start background jobs with SIGINT ignored, and Python then keeps
    # it ignored: restore the default so that Ctrl-C reaches the child.
    return subprocess.Popen([sys.executable, "-m", "hybrid_impedance.cli", str(cfg), "--out",
                             str(out), "--force", "--no-figures"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


@pytest.mark.parametrize("sig,code", [(signal.SIGKILL, -signal.SIGKILL),
                                      (signal.SIGINT, 130), (signal.SIGTERM, 130)])
def test_killed_mid_run_leaves_the_previous_result(previous, sig, code):
    out, before, _ = previous
    slow = write_config(out.parent / "slow.yaml", None)  # the full 3 s paper run
    proc = _start(slow, out)
    # the first case is simulating once its name is printed
    assert proc.stdout.readline().startswith("running case without_nn")
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    if sig != signal.SIGKILL:
        assert stderr.count("\n") == 1 and "interrupted" in stderr, stderr
    assert "Traceback" not in stderr
    assert_untouched(out, before)
    assert_marked_partial(out)


# -- --force -------------------------------------------------------------------------

def test_force_replaces_a_run_folder_completely(previous):
    out, before, new = previous
    stale = out / "stale_case.csv"
    stale.write_text("t\n0\n")
    assert main([str(new), "--out", str(out), "--no-figures"]) == 2
    assert stale.exists()
    assert main([str(new), "--out", str(out), "--force", "--no-figures"]) == 0
    assert not stale.exists()  # a replaced folder holds only the new run
    m = json.loads((out / "metrics.json").read_text())
    assert m["cases"]["without_nn"]["samples"] == 300
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith("run")) == ["run"]


# -- reproducibility and provenance ---------------------------------------------------

def test_same_config_and_seed_give_bit_identical_results(tmp_path):
    cfg = write_config(tmp_path / "paper.yaml", None)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([str(cfg), "--out", str(a), "--no-figures"]) == 0
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONHASHSEED="123")
    done = subprocess.run([sys.executable, "-m", "hybrid_impedance.cli", str(cfg), "--out",
                           str(b), "--no-figures"], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
    assert snapshot(a) == snapshot(b)  # logs and network weights too


def test_metrics_record_hash_seed_and_versions(previous):
    out, _, _ = previous
    meta = json.loads((out / "metrics.json").read_text())
    cfg = load_config(out / "config.resolved.yaml")
    assert meta["config_sha256"] == cfg.hash() and len(meta["config_sha256"]) == 64
    # the seed each case drew its random numbers from (none without the network)
    assert meta["seed"] == 0 and meta["seeds"] == {"without_nn": None, "with_nn": 0}
    assert meta["versions"]["hybrid_impedance"] == hybrid_impedance.__version__
    assert meta["versions"]["pinocchio"] == pinocchio.__version__
    assert meta["versions"]["numpy"] == np.__version__
    assert meta["inputs_sha256"] == {PUMA.name: hashlib.sha256(PUMA.read_bytes()).hexdigest()}


def test_the_top_level_seed_drives_the_network(tmp_path):
    def with_nn(seed):
        path = tmp_path / f"s{seed}.yaml"
        write_config(path, 0.3, seed=seed)
        cfg = yaml.safe_load(path.read_text())
        del cfg["cases"]["with_nn"]["compensator"]["init"]["seed"]
        path.write_text(yaml.safe_dump(cfg))
        out = tmp_path / f"r{seed}"
        assert main([str(path), "--out", str(out), "--no-figures"]) == 0
        meta = json.loads((out / "metrics.json").read_text())
        assert meta["seed"] == seed and meta["seeds"]["with_nn"] == seed
        return meta["cases"]["with_nn"]

    paper_seed = tmp_path / "p.yaml"
    write_config(paper_seed, 0.3)
    main([str(paper_seed), "--out", str(tmp_path / "p"), "--no-figures"])
    explicit = json.loads((tmp_path / "p" / "metrics.json").read_text())["cases"]["with_nn"]
    assert with_nn(0) == explicit  # init.seed 0 and seed 0 are the same draw
    # (over the first 0.3 s the tool has not touched the wall yet: compare positions)
    assert with_nn(1)["sse_pos"] != explicit["sse_pos"]


def test_sigterm_handler_is_restored_after_main(tmp_path):
    # main() turns SIGTERM into a clean interruption only while it runs
    assert main([str(tmp_path / "none.yaml")]) == 2
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_an_interrupt_a_library_wrapped_is_still_an_interrupt(capsys):
    """pydantic wraps a Ctrl-C that lands in a serializer in its own error: exit 130, not 1."""
    from hybrid_impedance.cli.guard import guarded_main

    def wrapped(argv):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise RuntimeError("Error calling function `_omit_ideal_sensors`") from ki

    assert guarded_main("hic-run", wrapped, [], "interrupted") == 130
    assert capsys.readouterr().err.strip() == "hic-run: interrupted"

    def bug(argv):
        raise RuntimeError("a bug")

    assert guarded_main("hic-run", bug, [], "interrupted") == 1
    assert "internal error: RuntimeError: a bug" in capsys.readouterr().err
