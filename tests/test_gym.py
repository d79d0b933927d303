"""The gymnasium environment: gymnasium's own checker passes for every registered id, the
observation is what a controller sees, and the plant, noise streams and seeds are the runner's
(a policy that returns the TDC law's commands gives the runner's trajectory bit for bit).
`PolicyController` puts a policy into `run`, `check-controller` and a study."""

from __future__ import annotations

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip(
    "gymnasium", reason="gymnasium is not installed (the optional extra: pip install .[gym])"
)

from gymnasium.utils.env_checker import check_env  # noqa: E402

from controllers.api import Observation  # noqa: E402
from tests.helpers import ROOT  # noqa: E402
from tests.helpers.cli import run_cli  # noqa: E402
from workbench.errors import UserError  # noqa: E402
from workbench.gym import ENV_IDS, AUVEnv, PolicyController  # noqa: E402
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller  # noqa: E402
from workbench.sim.runner import control_context, run  # noqa: E402
from workbench.sim.scenario import builtin_scenario  # noqa: E402
from workbench.sim.streams import streams  # noqa: E402

EXAMPLE = ROOT / "examples" / "gym_policy.py"
SHORT = builtin_scenario("paper-case1").with_(duration=3.0, steady_start=1.0)
# a current, a thruster limit that the start-up transient hits, and force-mode process noise
HARD = builtin_scenario("paper-case2").with_(
    duration=3.0, steady_start=1.0, current=(0.1, -0.05, 0.0), tau_max=60.0
)
OBSERVED = {"t", "z", "eta_r", "v_r", "a_r", "eta_r_next", "v_r_next", "a_r_next", "eta_hat"}


def tdc_policy(scenario, seed: int):
    """A policy that calls the built-in TDC law, reset as the runner resets it for `seed`."""
    law = make_controller(ControllerSpec("tdc"), controller_entries())
    law.reset(control_context(scenario, law, streams(seed)["controller"]))

    def policy(o: dict) -> np.ndarray:
        k = round(float(o["t"][0]) / scenario.T)
        refs = (o[key] for key in ("eta_r", "v_r", "a_r", "eta_r_next", "v_r_next", "a_r_next"))
        return law.step(Observation(k, o["t"][0], o["z"], *refs))

    return policy


def episode(env: AUVEnv, policy, seed: int | None = None) -> tuple[list, list, bool, bool]:
    obs, _ = env.reset(seed=seed)
    rewards, actions, terminated, truncated = [], [], False, False
    while not (terminated or truncated):
        action = policy(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        actions.append(np.asarray(action, float))
    return rewards, actions, terminated, truncated


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_check_env_passes_for_every_registered_id(env_id: str) -> None:
    env = gymnasium.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.scenario.name == ENV_IDS[env_id]


@pytest.mark.parametrize("scenario", [SHORT, HARD], ids=["paper-case1", "current+limit"])
def test_a_policy_calling_tdc_gives_the_runners_trajectory_bit_for_bit(scenario) -> None:
    trace = run(scenario, make_controller(ControllerSpec("tdc"), controller_entries()), seed=7)
    assert trace.status == "ok"
    env = AUVEnv(scenario, seed=7)
    _, actions, terminated, truncated = episode(env, tdc_policy(scenario, 7))
    assert truncated and not terminated
    np.testing.assert_array_equal(env.trajectory(), trace.eta)
    np.testing.assert_array_equal(np.array(actions), trace.tau)


def test_the_observation_holds_no_true_state_unless_oracle() -> None:
    obs, _ = AUVEnv(SHORT, seed=0).reset()
    assert set(obs) == OBSERVED
    env = AUVEnv(SHORT, seed=0, oracle=True)
    obs, _ = env.reset()
    assert set(obs) == OBSERVED | {"oracle_v_prev"}
    # oracle_v_prev is the true velocity one step back, as the runner hands it to a controller
    trace = run(SHORT, PolicyController(lambda o: np.full(3, 50.0)), seed=0)
    for k in range(1, 4):
        obs, *_ = env.step(np.full(3, 50.0))
        np.testing.assert_array_equal(obs["oracle_v_prev"], trace.nu[k - 1])
        assert not np.array_equal(obs["z"], trace.nu[k])  # z is measured, with noise


def test_reward_is_minus_weighted_error_and_effort() -> None:
    env = AUVEnv(SHORT, seed=1, error_weight=2.0, effort_weight=0.5)
    env.reset()
    action = np.array([10.0, -20.0, 5.0])
    _, reward, *_ = env.step(action)
    err = env.scenario.reference.sample(np.array([SHORT.T]))[0][0] - env.trajectory()[1]
    assert reward == pytest.approx(-(2.0 * np.sum(err**2) + 0.5 * np.sum(action**2)))


def test_divergence_terminates_the_episode() -> None:
    scenario = SHORT.with_(divergence_bound=0.5)
    rewards, _, terminated, truncated = episode(
        AUVEnv(scenario, seed=0), lambda obs: np.array([0.0, 0.0, -5000.0])
    )
    assert terminated and not truncated
    assert len(rewards) < scenario.n_steps and all(math.isfinite(r) for r in rewards)


def test_seeds_are_the_runners_and_bad_ones_are_one_line() -> None:
    env = AUVEnv(SHORT, seed=3)
    first, _ = env.reset()
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(first["z"], again["z"])
    other, _ = env.reset(seed=4)
    assert not np.array_equal(first["z"], other["z"])
    for bad in (-1, 2.5, 2**64, [1]):
        with pytest.raises(UserError, match="allowed integers 0 <= seed < 2\\*\\*63"):
            AUVEnv(SHORT, seed=bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))


def test_policy_controller_gives_the_same_run_as_the_law_it_calls() -> None:
    law = run(SHORT, make_controller(ControllerSpec("tdc"), controller_entries()), seed=2)
    wrapped = run(SHORT, PolicyController(tdc_policy(SHORT, 2)), seed=2)
    assert wrapped.status == "ok"
    np.testing.assert_array_equal(wrapped.eta, law.eta)
    np.testing.assert_array_equal(wrapped.tau, law.tau)


def test_the_example_policy_is_the_same_in_the_env_and_as_a_controller() -> None:
    from workbench.sim.registry import load_file_module

    module = load_file_module(str(EXAMPLE))
    env = AUVEnv(SHORT, seed=0)
    episode(env, module.hand_policy)
    trace = run(SHORT, module.HandPolicy(), seed=0)
    np.testing.assert_array_equal(env.trajectory(), trace.eta)


@pytest.mark.serial  # check-controller's step-time check bounds wall-clock percentiles by T
def test_the_example_policy_passes_check_controller_and_runs_in_a_study(tmp_path) -> None:
    rc, out, err = run_cli(["check-controller", f"{EXAMPLE}:HandPolicy", "--duration", "0.5"])
    assert rc == 0, out + err
    from workbench.study.api import run_study

    study = {
        "title": "policy",
        "seeds": 2,
        "scenario": [
            {"label": "short", "base": "paper-case1", "duration": 1.0, "steady_start": 0.5}
        ],
        "controller": [
            {"label": "policy", "name": f"{EXAMPLE}:HandPolicy"},
            {"label": "TDC", "name": "tdc"},
        ],
    }
    runs = run_study(study, out=tmp_path / "out", timing_reps=1)
    assert set(runs["status"]) == {"ok"} and len(runs) == 4
