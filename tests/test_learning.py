"""Bounded learning rules (σ-modification, e-modification, projection) of the network.

Each rule is checked against what the adaptive-control literature promises:
the weights stay inside a bound on a noisy run where the paper's rule drifts,
σ-modification is gradient descent on its modified cost (finite differences),
projection lands on the nearest point of the ball, and bad parameters are one
line naming the config key.
"""

import numpy as np
import pytest
import yaml

from hybrid_impedance.cli import main
from hybrid_impedance.control.compensators import (
    LearningRule,
    NetworkWeights,
    NeuralCompensator,
    leakage_gain,
)
from hybrid_impedance.errors import ConfigError, ParameterError
from hybrid_impedance.schema import NeuralNetwork

from .conftest import PAPER, PUMA

PSI = np.array([1.0, -0.5])


def _raw_gradient(nn: NeuralCompensator, eps: np.ndarray) -> float:
    """‖g‖ of eq 22–26's gradient at the current weights and input (before any rule)."""
    A1, W2, X = nn._A1, nn.w.W2, nn._X
    D1 = A1 * (1 - A1) * (W2.T @ eps)
    return float(np.sqrt(np.sum(np.outer(D1, X) ** 2) + D1 @ D1
                         + np.sum(np.outer(eps, A1) ** 2) + eps @ eps))


def _noisy_run(rule: LearningRule, steps: int = 20000, noise: float = 5.0):
    """ε = Ψ − Φ + white noise (σ = ``noise`` m/s²) on a slowly moving input, 1 ms steps.

    Returns (‖θ − θ₀‖ per step, max ‖g‖ over the run).
    """
    nn = NeuralCompensator(NetworkWeights.random(2, 10, np.random.default_rng(1)),
                           0.08, 0.8, rule)
    nn.reset(np.zeros(2))
    noise_rng = np.random.default_rng(0)
    dev, g_max = np.empty(steps), 0.0
    for k in range(steps):
        phi = nn.output(np.array([0.432, 0.2 * np.sin(0.5e-3 * k)]))
        eps = PSI - phi + noise_rng.normal(0.0, noise, 2)
        g_max = max(g_max, _raw_gradient(nn, eps))
        nn.update(eps)
        dev[k] = nn.weight_deviation()
    return dev, g_max


@pytest.fixture(scope="module")
def plain_drift():
    return _noisy_run(LearningRule())[0]


def test_plain_rule_drifts_under_noise(plain_drift):
    """The paper's rule: the weights wander further and further from θ₀ (the drift)."""
    n = len(plain_drift)
    assert plain_drift[n // 10] < plain_drift[-1]
    assert plain_drift[-1] > 8.0


def test_projection_keeps_weights_in_the_ball(plain_drift):
    R = 2.0
    dev, _ = _noisy_run(LearningRule("projection", radius=R))
    assert dev.max() <= R * (1 + 1e-12)
    assert plain_drift[-1] > 4 * R  # the same run without projection leaves the ball


def test_sigma_modification_stays_under_its_bound(plain_drift):
    """‖θ − θ₀‖ ≤ max‖g‖ · ℓ₁(h) (leakage_gain), and below the plain rule's drift."""
    sigma = 0.05
    dev, g_max = _noisy_run(LearningRule("sigma_modification", sigma=sigma))
    bound = g_max * leakage_gain(0.08, 0.8, sigma)
    assert dev.max() <= bound
    assert dev[-1] < 0.5 * plain_drift[-1]
    # the drift without leakage grows steadily; with it the deviation levels off
    n = len(dev)
    assert dev[n // 2:].max() < 1.5 * dev[: n // 2].max()


def test_e_modification_reduces_the_drift(plain_drift):
    dev, _ = _noisy_run(LearningRule("e_modification", nu=0.05))
    assert dev[-1] < 0.5 * plain_drift[-1]


def _loss(nn, X, target):
    return 0.5 * np.sum((target - nn.forward(X)[1]) ** 2)


@pytest.mark.parametrize("rule", ["sigma_modification", "e_modification"])
def test_modified_step_is_gradient_of_the_modified_cost(rule, rng):
    """With α = 0 a step is −η ∂L'/∂θ, L' = ½‖ε‖² + ½ s ‖θ − θ₀‖² by finite differences;
    s = σ (σ-modification) or ν‖ε‖ frozen at this step (e-modification)."""
    m, hidden, eta, k = 2, 4, 0.01, 0.3
    w0 = NetworkWeights.random(m, hidden, rng, scale=0.5)
    learning = LearningRule(rule, sigma=k) if rule == "sigma_modification" \
        else LearningRule(rule, nu=k)
    nn = NeuralCompensator(w0, eta=eta, alpha=0.0, learning=learning)
    nn.reset(np.zeros(m))
    # move θ away from θ₀ first so that the leakage term is not zero
    nn._theta += rng.normal(0, 0.2, nn._theta.size)
    theta0 = nn._theta0.copy()
    X, target = rng.normal(size=3 * m), rng.normal(size=m)
    A1, phi = nn.forward(X)
    eps = target - phi
    s = k if rule == "sigma_modification" else k * np.linalg.norm(eps)
    before = nn.theta
    nn._X[:], nn._A1[:] = X, A1
    nn.update(eps)
    step = nn.theta - before

    probe = NeuralCompensator(w0.copy(), eta=eta, alpha=0.0)
    h, grad = 1e-6, np.zeros_like(before)

    def cost(theta):
        probe._theta[:] = theta
        return _loss(probe, X, target) + 0.5 * s * np.sum((theta - theta0) ** 2)

    for i in range(before.size):
        e = np.zeros_like(before)
        e[i] = h
        grad[i] = (cost(before + e) - cost(before - e)) / (2 * h)
    assert np.allclose(step, -eta * grad, atol=1e-8)


def test_projection_is_the_nearest_point_of_the_ball(rng):
    """Outside: the step lands on the sphere, on the ray from θ₀ through the plain step's end;
    inside: identical to the paper's rule."""
    w0 = NetworkWeights.random(2, 3, rng)
    X, eps = rng.normal(size=6), np.array([30.0, -20.0])
    ends = {}
    for R in (1e-3, 1e3):
        for learning in (LearningRule(), LearningRule("projection", radius=R)):
            nn = NeuralCompensator(w0.copy(), 0.08, 0.8, learning)
            nn.reset(np.zeros(2))
            nn.output(X[:2])
            nn._X[:] = X
            nn._A1[:] = nn.forward(X)[0]
            nn.update(eps)
            ends[R, learning.rule] = nn.theta - nn._theta0
    plain = ends[1e-3, "backprop"]
    assert np.linalg.norm(plain) > 1e-3
    assert np.allclose(ends[1e-3, "projection"], plain * 1e-3 / np.linalg.norm(plain))
    assert np.array_equal(ends[1e3, "projection"], ends[1e3, "backprop"])


def test_default_rule_is_the_papers_bit_for_bit(rng):
    w0 = NetworkWeights.random(2, 10, rng)
    nns = [NeuralCompensator(w0, 0.08, 0.8), NeuralCompensator(w0, 0.08, 0.8, LearningRule())]
    r = np.random.default_rng(5)
    for nn in nns:
        nn.reset(np.zeros(2))
    for _ in range(200):
        x, eps = r.normal(size=2), r.normal(size=2)
        for nn in nns:
            nn.output(x)
            nn.update(eps)
    assert np.array_equal(nns[0].theta, nns[1].theta)


@pytest.mark.parametrize("eta,alpha,sigma", [
    (0.08, 0.8, 0.05), (0.08, 0.8, 0.5),   # real positive poles: 1/σ
    (0.08, 0.8, 1.0), (0.5, 0.0, 3.0),     # complex poles; one pole at −0.5
    (0.08, 0.8, 224.5),                    # real negative poles, near the limit
])
def test_leakage_gain_against_a_long_impulse_response(eta, alpha, sigma):
    c = (1 - alpha) * eta
    e = d = total = 0.0
    g = 1.0
    for _ in range(200000):
        d = alpha * d + c * (g - sigma * e)
        e += d
        total += abs(e)
        g = 0.0
    assert leakage_gain(eta, alpha, sigma) == pytest.approx(total, rel=1e-9)
    if (1 + alpha - c * sigma) ** 2 >= 4 * alpha and 1 + alpha - c * sigma > 0:
        assert leakage_gain(eta, alpha, sigma) == pytest.approx(1 / sigma)
    else:
        assert leakage_gain(eta, alpha, sigma) > 1 / sigma


def test_leakage_gain_is_infinite_past_the_limit():
    assert leakage_gain(0.08, 0.8, 3.6 / 0.016 * 1.001) == float("inf")


@pytest.mark.parametrize("kwargs,key", [
    ({"rule": "sigma_modification"}, "compensator.learning.sigma"),
    ({"rule": "e_modification", "nu": -1.0}, "compensator.learning.nu"),
    ({"rule": "projection", "radius": float("nan")}, "compensator.learning.radius"),
    ({"rule": "leaky"}, "compensator.learning.rule"),
])
def test_bad_rule_parameters_name_the_key(kwargs, key):
    # the core names its own parameter; the schema (API and YAML) the config key
    with pytest.raises(ParameterError) as core:
        LearningRule(**kwargs)
    assert core.value.key == key.removeprefix("compensator.learning.")
    assert "\n" not in str(core.value)
    with pytest.raises(ConfigError) as exc:
        NeuralNetwork(learning=kwargs)
    assert str(exc.value).startswith(key + ": ") and "\n" not in str(exc.value)


def test_unstable_leakage_is_refused_in_the_api():
    with pytest.raises(ConfigError, match="compensator.learning.sigma: .*2 \\(1 \\+ alpha\\)"):
        NeuralNetwork(learning=LearningRule("sigma_modification", sigma=1e4))


@pytest.mark.parametrize("learning,expect", [
    ({"rule": "projection"}, "cases.with_nn.compensator.learning.radius: rule 'projection' "
                             "needs radius > 0"),
    ({"rule": "sigma_modification", "sigma": 5000.0}, "cases.with_nn.compensator.learning."
                                                      "sigma: (1 - alpha) eta sigma"),
    ({"rule": "projectoin", "radius": 1.0}, "cases.with_nn.compensator.learning.rule"),
    ({"rule": "projection", "radius": 1.0, "sigm": 1.0}, "compensator.learning.sigm: "
                                                         "unknown key"),
])
def test_bad_learning_config_is_one_line_exit_2(tmp_path, capsys, learning, expect):
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    cfg["cases"]["with_nn"]["compensator"]["learning"] = learning
    bad = tmp_path / "cfg.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert expect in err and err.count("\n") == 1 and "Traceback" not in err


def test_config_learning_reaches_the_compensator(tmp_path):
    from hybrid_impedance.experiment.run import make_compensator
    from hybrid_impedance.schema.config import load_config

    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    cfg["cases"]["with_nn"]["compensator"]["learning"] = {"rule": "projection", "radius": 3.0}
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    loaded = load_config(path)
    spec = loaded.cases["with_nn"].compensator
    assert isinstance(spec, NeuralNetwork)
    assert spec.learning == LearningRule("projection", radius=3.0)
    comp = make_compensator(spec.model_copy(update={"init": spec.init.model_copy(
        update={"method": "random"})}), 2, lambda: None)[0]
    assert isinstance(comp, NeuralCompensator)
    assert comp.learning == LearningRule("projection", radius=3.0)
    # the paper's config leaves the rule at its default, and its resolved dump unchanged
    assert "learning" not in load_config(PAPER).raw["compensator"]
