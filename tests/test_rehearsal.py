"""The off-line hooks (rehearses/rehearse/artifacts/restore) and the ``rehearsal`` section.

Any compensator gets the same treatment the network gets: a rehearsal record
(the scored point's own uncompensated run in ``paper`` mode, another
reference and seed on the same plant in ``fair`` mode), its losses in the
run record, its files in the run folder.
"""

import numpy as np
import pytest
import yaml

import hybrid_impedance as hi
from hybrid_impedance.cli import main
from hybrid_impedance.control.compensators import (
    NeuralCompensator,
    NoCompensator,
    RehearsalOutcome,
)
from hybrid_impedance.errors import PluginError
from hybrid_impedance.experiment import rehearsal_case, run_case
from hybrid_impedance.experiment.api import ContactExperiment

from .conftest import PAPER, PUMA, short_case

DURATION = 0.4


class Recording(NoCompensator):
    """Φ = 0 (the compiled none), rehearsing: it keeps the record it was given."""

    def __init__(self, m, files=None):
        super().__init__(m)
        self.seen = []
        self.files = {"note.txt": b"rehearsed"} if files is None else files

    def rehearses(self):
        return True

    def rehearse(self, data):
        self.seen.append(data)
        return RehearsalOutcome((3.0, 1.0))

    def artifacts(self):
        return self.files


def _case(**overrides):
    return short_case(PAPER, "without_nn", DURATION, **overrides)


def test_paper_mode_rehearses_on_the_scored_points_own_run(tmp_path):
    exp = ContactExperiment(_case())
    comp = Recording(2)
    run = exp.run(comp, name="mine")
    (data,) = comp.seen
    base = exp.baseline()
    assert data.mode == "paper" and data.dt == exp.built().dt
    assert data.estimate is exp.built().estimate
    for name in ("t", "q", "dq", "tau", "tau_contact", "x_t", "eps"):
        assert np.array_equal(getattr(data, name), getattr(base, name), equal_nan=True), name
    assert run.training_losses == [3.0, 1.0] and run.artifacts == {"note.txt": b"rehearsed"}
    assert np.array_equal(run.result.f_e, base.f_e)  # Φ = 0: the run is the baseline's physics
    out = hi.ExperimentRun("x", {"mine": run}).save(tmp_path / "out", figures=False)
    assert (out / "mine_note.txt").read_bytes() == b"rehearsed"


def test_fair_mode_rehearses_on_another_reference_and_seed_of_the_same_plant():
    case = _case(rehearsal={"mode": "fair"}, seed=3)
    reh = rehearsal_case(case)
    keep = {"name", "task", "seed", "rehearsal"}
    assert reh.model_dump(exclude=keep) == case.model_dump(exclude=keep)  # same plant
    assert reh.seed == 3 + 100_000
    p0 = np.array(case.task.start.position)
    p1 = np.array(case.task.motion.end.position)
    assert np.allclose(reh.task.motion.end.position, p0 + 0.6 * (p1 - p0), atol=1e-15)
    assert reh.task.motion.profile == "quintic" and reh.task.force.profile == "quintic"
    assert reh.task.force.end == pytest.approx(0.7 * case.task.force.end, rel=1e-15)

    exp = ContactExperiment(case)
    comp = Recording(2)
    run = exp.run(comp, name="mine")
    (data,) = comp.seen
    base = exp.baseline()
    assert data.mode == "fair" and len(data.t) == len(base.t)
    assert not np.allclose(data.x_t, base.x_t)  # not the scored run
    # the rehearsal is the uncompensated run of that case, simulated apart
    rb = ContactExperiment(reh).baseline()
    assert np.array_equal(data.q, rb.q) and np.array_equal(data.tau, rb.tau)
    assert data.estimate is exp.built().estimate
    # the scored run is untouched by the rehearsal mode
    paper = ContactExperiment(_case(seed=3)).baseline()
    assert np.array_equal(run.result.f_e, paper.f_e) and np.array_equal(base.q, paper.q)


def test_one_fair_rehearsal_serves_every_case_that_shares_it():
    cache = {}
    nn = _case(rehearsal={"mode": "fair"},
               compensator={"type": "nn", "init": {"method": "offline", "epochs": 2}})
    ident = nn.model_copy(update={"compensator": hi.schema.IdentifiedSpec(), "name": "ident"})
    run_case(nn, cache=cache)
    rkey = rehearsal_case(nn).uncompensated_key()
    first = cache[rkey]
    run_case(ident, cache=cache)
    assert cache[rkey] is first
    assert nn.uncompensated_key() not in cache  # neither scored case needed the baseline


def test_network_fits_on_the_rehearsal_it_is_given():
    spec = {"type": "nn", "init": {"method": "offline", "epochs": 3, "seed": 0}}
    paper = run_case(_case(compensator=spec))
    fair = run_case(_case(compensator=spec, rehearsal={"mode": "fair"}))
    assert len(paper.training_losses) == len(fair.training_losses) == 3
    assert paper.training_losses != fair.training_losses
    assert not np.array_equal(paper.weights_initial.W1, fair.weights_initial.W1)
    # the paper's procedure by hand: the random draw, then the fit on the baseline's ε
    comp, w0, losses = hi.experiment.make_compensator(
        hi.schema.NeuralNetwork(**spec), 2, lambda: run_case(_case()).result)
    assert losses == paper.training_losses
    assert np.array_equal(w0.W1, paper.weights_initial.W1)


def test_network_artifacts_restore_its_weights(rng):
    w = hi.NetworkWeights.random(2, 5, rng)
    a = NeuralCompensator(w)
    a.update(np.array([0.3, -0.2]))  # weights move on-line
    b = NeuralCompensator(hi.NetworkWeights.random(2, 5, rng))
    b.restore(a.artifacts())
    assert np.array_equal(b.initial_weights.W1, a.w.W1) and np.array_equal(b.w.B2, a.w.B2)
    with pytest.raises(hi.errors.ParameterError, match="needs"):
        NeuralCompensator(hi.NetworkWeights.random(2, 4, rng)).restore(a.artifacts())
    with pytest.raises(hi.errors.ParameterError, match="nothing to restore"):
        NoCompensator(2).restore({})


def test_an_artifact_with_a_folder_is_refused():
    exp = ContactExperiment(_case())
    with pytest.raises(PluginError, match="plain file name"):
        exp.run(Recording(2, {"../escape.txt": b"x"}))


@pytest.mark.parametrize("rehearsal, key", [
    ({"mode": "fiar"}, "rehearsal.mode"),
    ({"mode": "fair", "motion_scale": 0.0}, "rehearsal.motion_scale"),
    ({"mode": "fair", "seed_offset": 0}, "rehearsal.seed_offset"),
    ({"mode": "fair", "force_scale": -1}, "rehearsal.force_scale"),
    ({"mode": "fair", "speed": 2}, "rehearsal.speed"),
])
def test_bad_rehearsal_is_one_line_exit_2(tmp_path, capsys, rehearsal, key):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    cfg["rehearsal"] = rehearsal
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert key in err and err.count("\n") == 1 and "Traceback" not in err


def test_fair_mode_with_an_unreachable_rehearsal_names_the_rehearsal():
    # the whole 3 s slide reversed and doubled leaves the arm's reach (only built, not run)
    case = short_case(PAPER, "without_nn", rehearsal={"mode": "fair", "motion_scale": -2.0})
    with pytest.raises(hi.errors.ReachabilityError, match=r"^rehearsal \(fair\): ") as exc:
        hi.experiment.run.prepare_experiment(hi.schema.Experiment(
            name="x", base=case, cases={"c": case}))
    assert "\n" not in str(exc.value)
