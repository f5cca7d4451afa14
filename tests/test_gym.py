"""The Gymnasium environments: Gymnasium's checker, a hand-written LQR policy scoring what ``simulate`` flies,
the vector env equal to single envs, seeding, the ends of an episode, bad options, rendering."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from controllers.tuning import load_tuning
from heli_mj.errors import InputError
from heli_mj.gym import ENV_IDS, HeliEnv, HeliVectorEnv
from heli_mj.gym.signals import EFFORT_WEIGHT, ERROR_SCALE
from heli_mj.plant.params import Params
from heli_mj.sim.setup import design_controllers
from heli_mj.sim.simulate import simulate

#: Gymnasium's checker warns that an unbounded Box is "probably too low/high": travel is unlimited (a slip
#: ring) and noise may take an encoder past a stop, so the observation is unbounded on purpose.
UNBOUNDED = "ignore:.*Box observation space (minimum|maximum) value is"
#: ... and recommends a normalised action box: the ``volts`` layout is the voltages in V on purpose (the default,
#: ``normalized``, is the one it recommends).
VOLTS = "ignore:.*we recommend using a symmetric and normalized space"


@pytest.mark.filterwarnings(UNBOUNDED, VOLTS)
@pytest.mark.parametrize(
    ("env_id", "options"),
    [
        ("HeliMJ/Stabilise-Locked-v0", {}),
        ("HeliMJ/Track-Free-v0", {"obs": "state", "action": "volts"}),  # quantised noisy encoders, free rig
        ("HeliMJ/Stabilise-Locked-v0", {"scenario": "thrust-loss-back", "travel": "locked"}),  # a fault
        ("HeliMJ/Travel30-v0", {"render_mode": "rgb_array", "width": 64, "height": 48}),  # its render check too
    ],
)
def test_gymnasiums_checker_passes(env_id, options):
    env = gymnasium.make(env_id, **options)
    check_env(env.unwrapped, skip_render_check="render_mode" not in options)
    env.close()


def test_every_registered_id_makes_resets_and_steps():
    for env_id in ENV_IDS.values():
        env = gymnasium.make(env_id)
        obs, info = env.reset(seed=1)
        assert env.observation_space.contains(obs)
        obs, reward, _terminated, _truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward)
        assert info["status"] == "ok"
        env.close()


def _lqr_policy(travel):
    """A hand-written LQR with N-bar on each axis, u = N-bar r - K x, as a policy on the full-state observation
    (the gains of the design ``simulate`` flies as controller ``lqr``)."""
    designs = design_controllers(controller="lqr", tuning=load_tuning("table3"), params=Params(), travel=travel)
    k_roll, n_roll = designs["roll"].K, designs["roll"].Nbar
    k_pitch, n_pitch = designs["pitch"].K, designs["pitch"].Nbar

    def policy(obs, v_coll0):
        phi, theta, phi_dot, theta_dot, w_cyc, w_coll = obs[3], obs[4], obs[6], obs[7], obs[9], obs[10]
        r_roll, r_pitch = obs[11], obs[12]
        v_cyc = n_roll * r_roll - k_roll @ np.array([phi, phi_dot, w_cyc])
        v_coll = v_coll0 + n_pitch * r_pitch - k_pitch @ np.array([theta, theta_dot, w_coll])
        return np.array([v_cyc, v_coll])

    return policy


def test_a_hand_written_lqr_policy_scores_what_simulate_flies():
    period = 0.01
    env = HeliEnv(task="Track-Locked", obs="state", action="volts", control_period=period, duration=6.0)
    policy = _lqr_policy("locked")
    obs, _ = env.reset(seed=0)
    v_coll0 = env.rigs.v_coll0
    states, total, steps = [obs], 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, v_coll0))
        states.append(obs)
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert (terminated, truncated, info["status"]) == (False, True, "ok")
    run = simulate(scenario="pitch+15-roll20", travel="locked", controller="lqr", control_period=period, duration=6.0)
    every = round(period / 0.001)
    ticks = np.arange(steps + 1) * every  # the samples each observation is of
    got = np.array(states)
    for col, sig in ((3, "phi"), (4, "theta"), (6, "phi_dot"), (7, "theta_dot")):
        np.testing.assert_allclose(got[:, col], run[sig][ticks], rtol=0, atol=1e-9, err_msg=sig)
    # The same controller's score through simulate: the reward of each period, from the run's signals.
    end = ticks[1:]
    err = np.stack([run["phi_ref"][end] - run["phi"][end], run["theta_ref"][end] - run["theta"][end]]) / ERROR_SCALE
    effort = (run["V_cyc"][ticks[:-1]] / 5.0) ** 2 + ((run["V_coll"][ticks[:-1]] - v_coll0) / 5.0) ** 2
    score = float(np.sum(1.0 - np.sum(err**2, axis=0) - EFFORT_WEIGHT * effort))
    assert total == pytest.approx(score, rel=0, abs=1e-6)
    assert steps == 600
    env.reset(seed=0)
    trim = env.rigs.fleet.prep.trims[0]
    idle = sum(env.step(np.array([trim.V_cyc, trim.V_coll]))[1] for _ in range(steps))  # the trim held: no step
    assert total > idle + 100.0  # the reward ranks following the reference above not following it


FAULTED = """description = "a thrust loss while the rigs fly: the kernel scales a rotor's gain in the model they share"
duration_s = 0.3
controller = "external"
travel = "free"
[[faults]]
kind = "thrust_loss"
rotor = "back"
fraction = 0.5
start_s = 0.1
"""


@pytest.mark.parametrize("case", ["noisy", "faulted"])
def test_rig_i_of_the_vector_env_is_the_single_env_seeded_seed_plus_i_through_an_autoreset(case, tmp_path):
    if case == "noisy":
        options = {"task": "Stabilise-Free", "duration": 0.3, "noise_deg": 0.05, "quantize": True}
    else:
        (tmp_path / "faulted.toml").write_text(FAULTED)
        options = {"task": "Stabilise-Free", "scenario": str(tmp_path / "faulted.toml"), "duration": 0.3}
    n, seed = 3, 7
    vec = HeliVectorEnv(num_envs=n, nthread=2, **options)  # rigs 1 and 2 share a thread, and its model
    singles = [HeliEnv(**options) for _ in range(n)]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, size=(40, n, 2))  # 30 steps an episode: one autoreset on the way
    vobs, _ = vec.reset(seed=seed)
    sobs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.array(sobs))
    done = np.zeros(n, dtype=bool)
    resets = 0
    for a in actions:
        vobs, vrew, vterm, vtrunc, _ = vec.step(a)
        for i, env in enumerate(singles):
            if done[i]:
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
                resets += 1
            else:
                o, r, te, tr, _ = env.step(a[i])
            np.testing.assert_array_equal(vobs[i], o)
            assert (vrew[i], vterm[i], vtrunc[i]) == (r, te, tr)
            done[i] = te or tr
    assert resets == n
    vec.close()


def test_two_threads_fly_the_rigs_as_one_does():
    kw = {"num_envs": 5, "task": "Stabilise-Locked", "duration": 0.5}
    one, two = HeliVectorEnv(nthread=1, **kw), HeliVectorEnv(nthread=2, **kw)
    a = np.random.default_rng(1).uniform(-1, 1, size=(20, 5, 2))
    np.testing.assert_array_equal(one.reset(seed=3)[0], two.reset(seed=3)[0])
    for step in a:
        for x, y in zip(one.step(step)[:4], two.step(step)[:4], strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_seed_reproduces_an_episode_and_another_seed_does_not():
    env = HeliEnv(task="Stabilise-Locked", noise_deg=0.1)
    a = np.full(2, 0.1)

    def episode(seed):
        obs = [env.reset(seed=seed)[0]]
        obs += [env.step(a)[0] for _ in range(20)]
        return np.array(obs)

    first, again, other = episode(5), episode(5), episode(6)
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    assert math.degrees(np.abs(first[0, :2]).max()) <= 10.0 + 0.5  # the start: within init_deg (+ noise)


def test_the_boom_on_its_stop_ends_the_episode():
    env = HeliEnv(task="Stabilise-Locked", init_deg=0.0)
    env.reset(seed=0)
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(np.array([0.0, -1.0]))  # 5 V below hover: it falls
        if terminated:
            break
    assert terminated
    assert not truncated
    assert info["status"] == "stop_contact"
    kept = HeliEnv(task="Stabilise-Locked", init_deg=0.0, terminate_on=[])
    kept.reset(seed=0)
    assert not any(kept.step(np.array([0.0, -1.0]))[2] for _ in range(300))  # the stop alone ends nothing


def test_a_rotor_held_at_the_amplifiers_limit_ends_the_episode():
    env = HeliEnv(
        task="Stabilise-Locked", scenario="amp-clip-3v", travel="locked", init_deg=0.0, terminate_on=["saturation"]
    )
    env.reset(seed=0)
    for _ in range(600):  # the amplifier clips at 3 V per rotor from t = 3 s; full cyclic asks 4 V of the front
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0]))
        if terminated:
            break
    assert terminated
    assert info["status"] == "saturation"
    assert 3.25 <= info["time_s"] < 3.4  # clipped longer than SATURATION_S = 0.25 s


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"task": "Hover"}, "task='Hover' is not valid; valid: Stabilise-Locked"),
        ({"obs": "pixels"}, "obs='pixels' is not valid; valid: encoders, state"),
        ({"action": "torque"}, "action='torque' is not valid; valid: normalized, volts"),
        ({"terminate_on": ["crash"]}, "terminate_on=\\['crash'\\] is not valid"),
        ({"control_period": 0.0105}, "control_period=0.0105"),
        ({"init_deg": 40.0}, "init_deg=40.0 is not valid"),
        ({"render_mode": "human"}, "render_mode='human' is not valid; valid: None, rgb_array"),
        ({"rig": "nope"}, "rig 'nope' is neither a shipped rig"),
        ({"travel": "loose"}, "travel='loose' is not valid"),
        ({"control_perod": 0.01}, "control_perod is not an option of the HeliMJ environments; valid: scenario, "),
        ({"scenario": 123}, "scenario=123 must be a Scenario, a shipped scenario name"),
    ],
)
def test_bad_options_are_refused_naming_the_value(options, match):
    with pytest.raises(InputError, match=match):
        HeliEnv(**options)


def test_bad_actions_are_refused():
    env = HeliEnv(task="Stabilise-Locked")
    env.reset(seed=0)
    with pytest.raises(InputError, match="must be finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(InputError, match=r"action of shape \(3,\) is not valid"):
        env.step(np.zeros(3))
    _obs, *_ = env.step(np.array([5.0, 0.0]))  # out of the box: clipped to it
    assert env.rigs.u[0, 0] == 5.0


def test_rgb_array_renders_the_rig_as_it_flies():
    env = gymnasium.make("HeliMJ/Track-Locked-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    first = env.render()
    for _ in range(100):
        env.step(np.array([1.0, 1.0]))
    later = env.render()
    assert first.shape == (120, 160, 3)
    assert first.dtype == np.uint8
    assert first.std() > 0
    assert not np.array_equal(first, later)
    env.close()


def test_a_misspelt_option_is_refused_by_gymnasium_make_and_the_vector_env():
    with pytest.raises(InputError, match="noise is not an option"):
        gymnasium.make("HeliMJ/Stabilise-Locked-v0", noise=0.1)
    with pytest.raises(InputError, match="noise is not an option"):
        HeliVectorEnv(num_envs=2, noise=0.1)
