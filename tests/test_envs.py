"""The registered environments: API checks, determinism, vectorisation, render, agents."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import hri_envs
from hri_envs.envs.base import action_to_angles, angles_to_action

ENV_IDS = list(hri_envs.ENVIRONMENTS)
SHORT = dict(episode_steps=30)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_and_sb3_env_checkers(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    env = gym.make(env_id, **SHORT)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_rollout(env_id):
    def rollout(seed):
        env = gym.make(env_id, **SHORT)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        trace, rewards = [np.concatenate([v.ravel() for v in obs.values()])], []
        for _ in range(50):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            trace.append(np.concatenate([v.ravel() for v in obs.values()]))
            rewards.append(r)
            if term or trunc:
                obs, _ = env.reset()
        env.close()
        return np.array(trace), np.array(rewards)

    a, ra = rollout(3)
    b, rb = rollout(3)
    c, _ = rollout(4)
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    assert not np.array_equal(a, c)


def test_make_in_fresh_interpreter_without_import():
    code = (
        "import gymnasium as gym, sys; env = gym.make('hri_envs:hri_envs/PepperMimic-v0', episode_steps=5); "
        "obs, _ = env.reset(seed=0); print(sorted(obs)); env.close()"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "['forecast', 'history', 'robot']" in out.stdout


def test_import_is_light():
    code = "import sys, hri_envs; print('torch' in sys.modules, 'pybullet' in sys.modules, 'predictors' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["False", "False", "False"], out.stdout + out.stderr


def test_async_vector_env_steps():
    envs = gym.make_vec("hri_envs/PepperMimic-v0", num_envs=2, vectorization_mode="async", **SHORT)
    obs, _ = envs.reset(seed=0)
    assert obs["history"].shape[0] == 2
    for _ in range(3):
        obs, rewards, term, trunc, infos = envs.step(envs.action_space.sample())
    assert rewards.shape == (2,) and np.all((rewards >= 0) & (rewards <= 1))
    envs.close()


def test_rgb_frame_shows_both_bodies():
    env = gym.make("hri_envs/PepperMimic-v0", render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (320, 480, 3) and frame.dtype == np.uint8
    scene = env.unwrapped._scene
    again, seg = scene.render(480, 320, segmentation=True)
    assert np.array_equal(again, frame)
    w = frame.shape[1]
    robot_px = seg[:, : w // 2] == scene.robot.body
    person_ids = list(scene.person.body_ids) + [scene.person.head_id]
    person_px = np.isin(seg[:, w // 2 :], person_ids)
    # Pepper fills a good part of the left view, the person a good part of the right one,
    # and they are drawn as such: a white robot, a colourful person.
    assert robot_px.mean() > 0.08, robot_px.mean()
    assert person_px.mean() > 0.03, person_px.mean()
    left, right = frame[:, : w // 2].astype(int), frame[:, w // 2 :].astype(int)
    robot_rgb, person_rgb = left[robot_px], right[person_px]
    assert np.ptp(robot_rgb, axis=1).mean() < 25  # grey-white shading
    assert np.ptp(person_rgb, axis=1).mean() > 60  # saturated red / blue / skin
    env.close()


def test_bad_actions_raise_clear_errors():
    env = gym.make("hri_envs/PepperMimic-v0", **SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.full(12, np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(5))
    env.close()
    env.close()  # twice is fine


def test_reset_step_close_orders():
    env = gym.make("hri_envs/PepperMimic-v0", **SHORT).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))
    env.close()  # close before any reset
    env.reset(seed=1)
    env.reset(seed=2)  # reset twice
    env.step(np.zeros(12))
    env.close()
    env.reset(seed=3)  # reopening after close works
    env.step(np.zeros(12))
    env.close()


def test_action_mapping_round_trip():
    rng = np.random.default_rng(0)
    a = rng.uniform(-1, 1, size=(100, 12))
    assert np.allclose(angles_to_action(action_to_angles(a)), a)
    from hri_envs.robots.pepper_model import limits

    lower, upper, _ = limits()
    assert np.allclose(action_to_angles(-np.ones(12)), lower) and np.allclose(action_to_angles(np.ones(12)), upper)


@pytest.mark.parametrize("representation,dim", [("pepper", 12), ("positions", 96), ("expmap", 99)])
def test_representations_and_no_predictor(representation, dim):
    env = gym.make("hri_envs/PepperMimic-v0", representation=representation, predictor=None, **SHORT)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"history", "robot"}
    assert obs["history"].shape == (10, dim)
    assert env.observation_space.contains(obs)
    env.close()


def test_reward_terms_in_info_add_up():
    env = gym.make("hri_envs/PepperMimic-v0", **SHORT)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    terms = {k: v for k, v in info.items() if k.startswith("reward_")}
    assert len(terms) >= 2
    assert sum(terms.values()) == pytest.approx(reward, abs=1e-9)
    env.close()


def _mean_reward(env, policy, episodes=2):
    total, n = 0.0, 0
    for ep in range(episodes):
        obs, info = env.reset(seed=100 + ep)
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(policy(env, obs, info))
            total += r
            n += 1
            done = term or trunc
    return total / n


def test_retarget_agent_beats_random_on_mimic():
    env = gym.make("hri_envs/PepperMimic-v0", episode_steps=60)
    rng = np.random.default_rng(0)
    retarget_reward = _mean_reward(env, lambda e, obs, info: obs["history"][-1])
    random_reward = _mean_reward(env, lambda e, obs, info: rng.uniform(-1, 1, 12))
    env.close()
    assert retarget_reward > 0.7, retarget_reward
    assert retarget_reward > random_reward + 0.4, (retarget_reward, random_reward)


def test_oracle_forecast_beats_current_pose_on_anticipate():
    env = gym.make("hri_envs/PepperAnticipate-v0", predictor="oracle", episode_steps=60)
    h = env.unwrapped.horizon
    assert h == 10
    oracle = _mean_reward(env, lambda e, obs, info: obs["forecast"][h - 1])
    current = _mean_reward(env, lambda e, obs, info: obs["history"][-1])
    env.close()
    assert oracle > current + 0.03, (oracle, current)


def test_blind_mimic_feeds_forecasts_after_the_prefix():
    env = gym.make("hri_envs/PepperBlindMimic-v0", predictor="constant_velocity", episode_steps=80)
    obs, info = env.reset(seed=0)
    flags = [obs["observed"][0]]
    histories = [obs["history"][-1].copy()]
    for _ in range(79):
        obs, r, term, trunc, info = env.step(obs["history"][-1])
        flags.append(obs["observed"][0])
        histories.append(obs["history"][-1].copy())
    flags = np.array(flags)
    assert flags[:50].all() and not flags[50:].any()  # 2 s observed, then blind
    unwrapped = env.unwrapped
    # After blindness the history is the forecaster's belief, not the truth.
    truth = unwrapped.truth.encoded[unwrapped.frame_index - 10 : unwrapped.frame_index + 1]
    assert not np.allclose(np.array(histories[-11:]), truth, atol=1e-3)
    env.close()


def test_the_blind_clock_counts_the_blind_steps_in_single_and_vector_envs():
    """blind_clock=True: 0 while the person is seen, then k / blind steps at the k-th blind
    step, 1 when the last action is chosen; the vector env gives every episode the same."""
    kwargs = dict(predictor="zero_velocity", episode_steps=60, observed_s=1.0, blind_clock=True)
    env = gym.make("hri_envs/PepperBlindMimic-v0", **kwargs)
    assert env.observation_space["blind_clock"] == gym.spaces.Box(0.0, 1.0, (1,), np.float32)
    obs, _ = env.reset(seed=0)
    clock, observed = [obs["blind_clock"][0]], [obs["observed"][0]]
    for _ in range(59):
        obs, *_ = env.step(obs["history"][-1])
        clock.append(obs["blind_clock"][0])
        observed.append(obs["observed"][0])
    env.close()
    clock, observed = np.array(clock), np.array(observed)
    assert observed[:25].all() and not observed[25:].any()  # 1 s of 25 fps seen, then 35 blind steps
    assert (clock[:25] == 0).all()
    np.testing.assert_allclose(clock[25:], np.arange(1, 36) / 35, rtol=1e-6)
    venv = gym.make_vec("hri_envs/PepperBlindMimic-v0", num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = venv.reset(seed=0)
    for _ in range(30):
        obs, *_ = venv.step(np.zeros((3, 12), np.float32))
    venv.close()
    np.testing.assert_allclose(obs["blind_clock"][:, 0], clock[30], rtol=1e-6)
    assert "blind_clock" not in gym.make("hri_envs/PepperBlindMimic-v0").observation_space.spaces  # opt-in
    with pytest.raises(ValueError, match="blind_clock=True times the blind part.*never hidden"):
        gym.make("hri_envs/PepperMimic-v0", blind_clock=True)
    with pytest.raises(TypeError, match="blind_clock must be True or False"):
        gym.make("hri_envs/PepperBlindMimic-v0", blind_clock="yes")


def test_action_labels_reach_a_streaming_forecaster(h36m_dir):
    from hri_envs.forecasting import Forecaster

    class Spy(Forecaster):
        def predict(self, history, horizon, actions=None):
            self.seen = actions
            return np.repeat(history[:, -1:], horizon, axis=1)

    for labels in (True, False):
        spy = Spy()
        env = gym.make(
            "hri_envs/PepperMimic-v0",
            motion="h36m",
            data_dir=str(h36m_dir),
            subjects=[11],
            predictor=spy,
            action_labels=labels,
            episode_steps=3,
        )
        env.reset(seed=0)
        env.step(np.zeros(12))
        assert spy.seen == ([env.unwrapped.clip.action] if labels else None)
        env.close()


def test_human_render_without_a_display_is_a_clear_error_not_a_dead_interpreter():
    import os

    # Gymnasium's own checker with its render check on, in a fresh interpreter without DISPLAY
    code = (
        "import gymnasium as gym, hri_envs\n"
        "from gymnasium.utils.env_checker import check_env\n"
        "try:\n"
        "    env = gym.make('hri_envs/PepperMimic-v0', render_mode='human', episode_steps=5)\n"
        "    check_env(env.unwrapped)\n"
        "except RuntimeError as e:\n"
        "    print('ERROR:', e)\n"
        "print('interpreter alive')\n"
    )
    envvars = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=envvars)
    assert out.returncode == 0, out.stderr
    assert "ERROR: render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array'" in out.stdout
    assert "interpreter alive" in out.stdout
    # a DISPLAY that answers nowhere is caught the same way
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env={**envvars, "DISPLAY": ":97"}
    )
    assert "cannot connect to X server ':97'" in out.stdout and "interpreter alive" in out.stdout


@pytest.mark.slow
def test_demonstrate_gui_without_a_display_exits_at_once():
    import os

    envvars = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.demonstrate",
            "--robot",
            "sim",
            "--agent",
            "retarget",
            "--gui",
            "--duration",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=envvars,
    )
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "--gui needs a display (DISPLAY is not set)" in out.stderr
    assert out.stderr.count("\n") <= 2, out.stderr


def test_blind_mimic_without_a_forecaster_holds_the_last_seen_pose():
    env = gym.make("hri_envs/PepperBlindMimic-v0", predictor=None, episode_steps=60, observed_s=1.0)
    obs, _ = env.reset(seed=0)
    rows = []
    for _ in range(60):
        obs, r, term, trunc, _ = env.step(obs["history"][-1])
        rows.append(obs["history"][-1].copy())
        assert np.isfinite(r)
    assert trunc
    rows = np.array(rows)
    # blind from step 25: the believed pose never changes after the last seen one
    assert np.array_equal(rows[25:], np.repeat(rows[24:25], 35, axis=0))
    assert not np.array_equal(rows[0], rows[24])
    env.close()


def test_stepping_after_the_episode_is_over_asks_for_reset():
    env = gym.make("hri_envs/PepperMimic-v0", episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, trunc, _ = env.step(np.zeros(12))
    assert trunc
    with pytest.raises(RuntimeError, match=r"episode is over .*call reset\(\)"):
        env.step(np.zeros(12))
    env.reset(seed=1)
    env.step(np.zeros(12))  # a new episode steps again
    env.close()


@pytest.mark.parametrize("env_id, steps", [("hri_envs/PepperMimic-v0", 260), ("hri_envs/PepperBlindMimic-v0", 170)])
def test_episode_steps_above_the_default_is_the_episode_length(env_id, steps):
    env = gym.make(env_id, episode_steps=steps, predictor=None)
    env.reset(seed=0)
    n = 0
    while True:
        n += 1
        _, _, term, trunc, _ = env.step(np.zeros(12))
        if term or trunc:
            break
    assert n == steps
    env.close()


@pytest.mark.parametrize(
    "kwargs, error, words",
    [
        (dict(motion="h36m", subjects="11"), TypeError, "subjects must be a subject number or a sequence"),
        (dict(motion="h36m", subjects=[12]), ValueError, "12 is not a Human3.6M subject"),
        (dict(subjects=[11]), ValueError, "only read with motion='h36m'"),
        (
            dict(data_dir="/nonexistent/h36m"),
            ValueError,
            "data_dir='/nonexistent/h36m' is only read with motion='h36m'",
        ),
        (dict(distance=0), ValueError, "distance must be > 0"),
        (dict(distance=-1.0), ValueError, "distance must be > 0"),
        (dict(distance=float("nan")), ValueError, "distance must be a finite number"),
        (dict(distance="far"), TypeError, "distance must be a number"),
        (dict(mirror="no"), TypeError, "mirror must be True or False"),
        (dict(action_labels=1), TypeError, "action_labels must be True or False"),
        (dict(horizon_ms=float("inf")), ValueError, "horizon_ms must be a finite number"),
        (dict(observed_s=float("nan")), ValueError, "observed_s must be a finite number"),
        (dict(episode_steps=2.5), ValueError, "episode_steps must be a positive integer"),
        (dict(episode_steps=True), ValueError, "episode_steps must be a positive integer"),
        (dict(render_size=(0, 10)), ValueError, "render_size must be"),
        (dict(predictor_kwargs=[1]), TypeError, "predictor_kwargs must be a dict"),
        (dict(histroy_len=3), TypeError, "unknown keyword 'histroy_len'; did you mean 'history_len'?"),
    ],
)
def test_every_keyword_is_validated(kwargs, error, words):
    with pytest.raises(error, match=words.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        gym.make("hri_envs/PepperMimic-v0", **kwargs)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("representation", ["pepper", "expmap"])
def test_a_non_finite_forecast_is_an_error_naming_the_forecaster(bad, representation):
    from hri_envs.forecasting import Forecaster

    class Broken(Forecaster):
        name = "broken_model"

        def predict(self, history, horizon, actions=None):
            out = np.repeat(history[:, -1:], horizon, axis=1)
            out[0, 3, 7] = bad
            return out

    env = gym.make("hri_envs/PepperMimic-v0", predictor=Broken(), representation=representation, episode_steps=5)
    with pytest.raises(
        ValueError, match="forecaster 'broken_model' returned a non-finite forecast .*frame 3, column 7"
    ):
        env.reset(seed=0)
    env.close()


def test_warmup_and_the_replayed_person_do_not_depend_on_the_forecaster():
    infos = {}
    for predictor in (None, "zero_velocity"):
        env = gym.make("hri_envs/PepperMimic-v0", predictor=predictor, episode_steps=5)
        obs, info = env.reset(seed=7)
        infos[predictor] = (
            env.unwrapped.warmup,
            info["frame"],
            obs["history"].copy(),
            env.unwrapped.clip.angles[:80].copy(),
        )
        env.close()
    a, b = infos[None], infos["zero_velocity"]
    assert a[0] == b[0] == 50 and a[1] == b[1] == 49
    assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])


@pytest.mark.parametrize("continuation", ["rollout", "rollout_1s_hold", "feedback"])
def test_blind_continuation_rollout_plays_one_long_forecast(continuation):
    from hri_envs.forecasting import Forecaster

    class Ramp(Forecaster):
        """Continues the last frame-to-frame change; records the horizons it was asked for."""

        def __init__(self):
            super().__init__(history_length=50)
            self.horizons = []

        def predict(self, history, horizon, actions=None):
            self.horizons.append(horizon)
            step = history[:, -1:] - history[:, -2:-1]
            return history[:, -1:] + step * np.arange(1, horizon + 1)[None, :, None]

    fc = Ramp()
    env = gym.make(
        "hri_envs/PepperBlindMimic-v0", predictor=fc, episode_steps=40, observed_s=0.4, blind_continuation=continuation
    )
    env.reset(seed=0)
    believed = []
    for _ in range(40):
        _, _, _, trunc, info = env.step(np.zeros(12))
        if not info["observed"]:
            believed.append(env.unwrapped.belief.believed[0, -1].copy())
    assert len(believed) == 31  # steps 10..40 return a blind observation
    asked = fc.horizons[10:]  # reset + 9 observed steps forecast 10 frames each
    if continuation == "rollout":
        # one call when the person disappears, for the rest of the episode plus the forecast length
        assert asked == [31 + 10] and fc.horizons[:10] == [10] * 10
    elif continuation == "rollout_1s_hold":
        # one second forecast, then its last frame held for the rest of the blind period
        assert asked == [25]
        assert np.array_equal(np.stack(believed[25:]), np.repeat(believed[24][None], 6, axis=0))
        believed = believed[:25]
    else:
        assert asked == [10] * 31
    # a ramp fed back or rolled out is the same straight line: both believe the same frames
    steps = np.diff(np.stack(believed), axis=0)
    np.testing.assert_allclose(steps, np.repeat(steps[:1], len(steps), axis=0), atol=1e-4)
    env.close()
    with pytest.raises(ValueError, match="blind_continuation='later'"):
        gym.make("hri_envs/PepperBlindMimic-v0", blind_continuation="later")


def test_a_forecast_ghost_reaching_towards_the_robot_stays_out_of_the_robot_view():
    from hri_envs.forecasting import Forecaster

    class Reaching(Forecaster):
        """The last pose moved 1.2 m towards the robot: through the robot-view camera."""

        def predict(self, history, horizon, actions=None):
            return np.repeat(history[:, -1:], horizon, axis=1)

    env = gym.make("hri_envs/PepperAnticipate-v0", predictor=Reaching(), render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    scene = env.unwrapped._scene
    local = np.asarray(scene._ghost_world)
    scene.ghost.set_pose(local)  # where the env put it ...
    toward = local - np.array([1.2, 0.0, 0.0])  # ... and a pose through the camera in front of the person
    scene._ghost_world = toward
    scene.ghost.set_pose(toward)
    _, seg = scene.render(480, 320, segmentation=True)
    ghost_ids = list(scene.ghost.body_ids) + [scene.ghost.head_id]
    assert not np.isin(seg[:, :240], ghost_ids).any()  # the robot's view: no ghost
    assert np.isin(seg[:, 240:], ghost_ids).any()  # the person's view still shows it
    env.close()


def failing_forecaster(n=4):
    """A zero-velocity forecaster that raises on its ``n``-th call (a model failing mid-episode)."""
    from hri_envs.forecasting import Forecaster

    class Failing(Forecaster):
        calls = 0

        def predict(self, history, horizon, actions=None):
            self.calls += 1
            if self.calls == n:
                raise FloatingPointError("the model blew up")
            return np.repeat(history[:, -1:], horizon, axis=1)

    return Failing()


def test_a_step_that_raises_asks_for_reset_instead_of_going_on_half_advanced():
    env = gym.make(
        "hri_envs/PepperMimic-v0", predictor=failing_forecaster(4), robot_model="kinematic", **SHORT
    ).unwrapped
    env.reset(seed=0)  # call 1
    for _ in range(2):  # calls 2, 3
        env.step(np.zeros(12))
    frame = env.frame_index
    with pytest.raises(FloatingPointError, match="blew up"):
        env.step(np.zeros(12))  # call 4: the motors moved, the belief did not finish
    for _ in range(2):  # caught and stepped again: refused, with the reason, every time
        with pytest.raises(
            RuntimeError, match=r"step\(\) raised FloatingPointError: the model blew up.*call reset\(\)"
        ):
            env.step(np.zeros(12))
    assert env.frame_index in (frame, frame + 1)
    obs, info = env.reset(seed=0)
    assert info["frame"] == env.warmup - 1
    _, reward, _, _, info = env.step(np.zeros(12))  # a new episode steps again
    assert np.isfinite(reward) and info["frame"] == env.warmup
    env.close()


def test_argument_errors_name_the_argument():
    env = gym.make("hri_envs/PepperMimic-v0", robot_model="kinematic", **SHORT).unwrapped
    with pytest.raises(TypeError, match=r"seed must be an int or None, got 2\.0 \(float\)"):
        env.reset(seed=2.0)
    with pytest.raises(TypeError, match=r"seed must be an int or None, got '3' \(str\)"):
        env.reset(seed="3")
    env.reset(seed=0)
    action = np.zeros(12)
    action[4] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf: nan at joint 4 \(LElbowYaw\)"):
        env.step(action)
    env.step(np.zeros(12))  # a refused action changes nothing: the episode goes on
    env.close()
    with pytest.raises(RuntimeError, match=r"step\(\) after close\(\): call reset\(\)"):
        env.step(np.zeros(12))
    env.reset(seed=1)
    env.step(np.zeros(12))
    env.close()


class _HalfHeldForecaster:
    """Forecasts the newest frame held for the first half of the horizon, then moving: the
    observation mixes frames it reuses and frames it encodes."""

    name = "half_held"

    def predict(self, history, horizon, actions=None):
        history = np.asarray(history, dtype=np.float32)
        last = history[:, -1:]
        out = np.repeat(last, horizon, axis=1)
        out[:, horizon // 2 :, 6:] += 0.05 * np.arange(1, horizon - horizon // 2 + 1, dtype=np.float32)[None, :, None]
        return out


@pytest.mark.parametrize("predictor", ["zero_velocity", "constant_velocity", _HalfHeldForecaster()])
@pytest.mark.parametrize("representation", ["pepper", "positions", "expmap"])
def test_the_forecast_observation_is_the_encoding_of_the_forecast_frames(predictor, representation):
    from hri_envs.envs.episode import encode_forecast

    env = gym.make("hri_envs/PepperMimic-v0", predictor=predictor, representation=representation)
    obs, _ = env.reset(seed=3)
    belief = env.unwrapped.engine.belief
    held_counts = []
    for _ in range(5):
        expected = encode_forecast(belief.forecast, representation, True)[0]
        np.testing.assert_allclose(obs["forecast"], expected, atol=1e-6)
        held_counts.append(int(np.all(belief.forecast[0] == belief.believed[0, -1], axis=-1).sum()))
        obs, *_ = env.step(env.action_space.sample())
    env.close()
    # the three forecasters hold all, none and half of the frames: both paths are exercised
    expected_held = {"zero_velocity": 10, "constant_velocity": 0}.get(
        predictor if isinstance(predictor, str) else "", 5
    )
    assert held_counts == [expected_held] * 5


def test_a_zero_velocity_step_retargets_no_forecast_frame(monkeypatch):
    """The default forecaster's frames are the newest believed one: the observation reuses its
    history row, so a step runs no forward kinematics or retargeting for the forecast (the
    step's largest cost beyond the physics before); a moving forecast is still encoded."""
    import hri_envs.envs.episode as episode

    calls = []
    real = episode.encode
    monkeypatch.setattr(episode, "encode", lambda frames, *a, **k: calls.append(len(frames)) or real(frames, *a, **k))
    for predictor, expected in (("zero_velocity", []), ("constant_velocity", [10] * 5)):
        env = gym.make("hri_envs/PepperMimic-v0", predictor=predictor)
        env.reset(seed=0)
        calls.clear()
        for _ in range(5):
            env.step(env.action_space.sample())
        env.close()
        assert calls == expected, predictor
