"""hri_envs/PepperFollow-v0: the API, the vector env against N single envs, the base model, the
reward and its terms, collisions, the walking person's path, the followers and the render."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import hri_envs  # noqa: F401  (registers the ids)
from hri_envs.envs.follow_engine import DT, HolonomicBase, to_robot_frame

ID = "hri_envs/PepperFollow-v0"
KIN = dict(robot_model="kinematic")


class Approaching:
    """A motion source of generated idle clips whose root walks backwards, towards the robot,
    at 0.2-0.6 m/s (drawn per clip): some episodes end in a collision, some do not."""

    def __init__(self, speeds=(0.2, 0.6)):
        from hri_envs.motion.sources import SyntheticSource

        self.source = SyntheticSource(["idle"])
        self.speeds = speeds

    def sample(self, rng, min_frames):
        from hri_envs.envs.follow_motion import with_root_path

        clip = self.source.sample(rng, min_frames)
        xy = np.zeros((len(clip), 2))
        xy[:, 0] = -rng.uniform(*self.speeds) * np.arange(len(clip)) * DT
        return with_root_path(clip, xy, np.zeros(len(clip)))


CLOSE = dict(motion=Approaching())


def _vec(n, **kwargs):
    return gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def test_gymnasium_and_sb3_checkers_and_spaces():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(ID, episode_steps=30)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    assert env.action_space.shape == (3,)
    assert {k: v.shape for k, v in env.observation_space.items()} == {
        "history": (10, 12),
        "path": (10, 2),
        "path_forecast": (25, 2),
        "base": (3,),
    }
    env.close()
    env = gym.make(ID, episode_steps=30, predictor="constant_velocity")  # a pose forecast too
    assert env.observation_space["forecast"].shape == (10, 12)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_make_vec_spaces_seeding_and_same_step_autoreset():
    """The vector env's spaces batch the single env's, a seed replays its episodes, and a
    collision under SAME_STEP autoreset returns the next episode's first observation."""
    venv = _vec(3, episode_steps=200, autoreset_mode="same_step", **KIN, **CLOSE)
    assert venv.single_observation_space == gym.make(ID, **KIN).observation_space
    assert venv.action_space.shape == (3, 3) and venv.observation_space["path"].shape == (3, 10, 2)
    obs, info = venv.reset(seed=1)
    assert venv.observation_space.contains(obs)
    again, _ = venv.reset(seed=1)
    assert all(np.array_equal(obs[k], again[k]) for k in obs)
    forward = np.tile(np.array([1.0, 0.0, 0.0], np.float32), (3, 1))
    for _ in range(200):
        obs, reward, term, trunc, info = venv.step(forward)
        assert venv.observation_space.contains(obs)
        if term.any():
            break
    assert term.any() and not trunc.any()
    row = int(np.flatnonzero(term)[0])
    assert info["final_info"]["collided"][row] and info["final_info"]["distance"][row] < 0.5
    assert info["frame"][row] == venv.unwrapped.warmup - 1 and not info["collided"][row]
    assert reward[row] < -9.0  # the collision's cost (10), less the step's band and facing terms
    venv.close()


def _singles_and_vector(n, steps, seed=10, **kwargs):
    """Step N single envs (seeds seed + i, reset after an episode ends as NEXT_STEP autoreset
    does) and the vector env with the same actions (mostly forward, so some episodes collide);
    returns the largest observation, reward and info gaps and the (terminated, truncated) counts."""
    venv = _vec(n, **kwargs)
    singles = [gym.make(ID, **kwargs) for _ in range(n)]
    rng = np.random.default_rng(0)
    vobs, _ = venv.reset(seed=seed)
    sobs = [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]
    done = [False] * n
    obs_gap = reward_gap = info_gap = 0.0
    ends = np.zeros(2, dtype=int)
    for _ in range(steps):
        for key in vobs:
            obs_gap = max(obs_gap, float(np.abs(vobs[key] - np.stack([o[key] for o in sobs])).max()))
        actions = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        actions[:, 0] = rng.uniform(0.5, 1.0, n)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        rewards = []
        for i, env in enumerate(singles):
            if done[i]:
                sobs[i], _ = env.reset()
                rewards.append(0.0)
                done[i] = False
                continue
            sobs[i], r, term, trunc, info = env.step(actions[i])
            assert (term, trunc) == (bool(vterm[i]), bool(vtrunc[i]))
            info_gap = max(info_gap, abs(info["following_rate"] - vinfo["following_rate"][i]))
            info_gap = max(info_gap, float(np.abs(info["robot_pose"] - vinfo["robot_pose"][i]).max()))
            rewards.append(r)
            done[i] = term or trunc
        ends += [int(vterm.sum()), int(vtrunc.sum())]
        reward_gap = max(reward_gap, float(np.abs(vrew - np.array(rewards)).max()))
    venv.close()
    for env in singles:
        env.close()
    return obs_gap, reward_gap, info_gap, ends


def test_vector_env_equals_n_single_envs_kinematic_bit_for_bit():
    obs_gap, reward_gap, info_gap, (terminated, truncated) = _singles_and_vector(
        4, 160, episode_steps=60, **KIN, **CLOSE
    )
    assert terminated >= 2 and truncated >= 2, (terminated, truncated)  # both ends, and autoresets
    assert obs_gap == 0.0 and reward_gap == 0.0 and info_gap == 0.0, (obs_gap, reward_gap, info_gap)


@pytest.mark.slow
def test_vector_env_equals_n_single_envs_with_pybullet_and_a_pose_forecast():
    obs_gap, reward_gap, info_gap, (_, truncated) = _singles_and_vector(
        3, 30, episode_steps=12, predictor="constant_velocity", trajectory_forecaster="oracle"
    )
    assert truncated == 6
    assert obs_gap == 0.0 and reward_gap == 0.0 and info_gap == 0.0, (obs_gap, reward_gap, info_gap)


def test_motor_models_give_the_same_base_and_reward():
    """Only the head and arms differ between the motor models: the base, the person and the
    reward are the same numbers."""
    traces = []
    for model in ("kinematic", "pybullet"):
        env = gym.make(ID, robot_model=model, episode_steps=40)
        env.reset(seed=5)
        rng = np.random.default_rng(1)
        trace = [env.step(rng.uniform(-1, 1, 3).astype(np.float32))[1:] for _ in range(40)]
        traces.append(([r for r, *_ in trace], trace[-1][-1]["robot_pose"], trace[-1][-1]["distance"]))
        env.close()
    (ra, pa, da), (rb, pb, db) = traces
    assert ra == rb and np.array_equal(pa, pb) and da == db


def test_base_respects_speed_and_acceleration_limits():
    base = HolonomicBase(2, max_linear=0.35, max_angular=1.0, linear_accel=0.3, angular_accel=0.3)
    rng = np.random.default_rng(0)
    previous = base.velocity.copy()
    for _ in range(300):
        base.command(rng.uniform(-2, 2, (2, 3)), np.ones(2, bool))
        v = base.velocity
        assert np.all(np.hypot(v[:, 0], v[:, 1]) <= 0.35 + 1e-12) and np.all(np.abs(v[:, 2]) <= 1.0 + 1e-12)
        assert np.all(np.hypot(*(v[:, :2] - previous[:, :2]).T) <= 0.3 * DT + 1e-12)
        assert np.all(np.abs(v[:, 2] - previous[:, 2]) <= 0.3 * DT + 1e-12)
        previous = v.copy()
    # full speed ahead from rest: 0.35 m/s after 0.35 / 0.3 s, then 0.35 * DT a step
    base = HolonomicBase(1, 0.35, 1.0, 0.3, 0.3)
    for _ in range(60):
        base.command(np.array([[1.0, 0.0, 0.0]]), np.ones(1, bool))
    assert base.velocity[0, 0] == pytest.approx(0.35) and base.pose[0, 1] == 0.0
    assert base.pose[0, 0] == pytest.approx(0.35 * 60 * DT - 0.35**2 / (2 * 0.3), abs=0.01)


def test_robot_frame():
    pose = np.array([[1.0, 2.0, np.pi / 2]])
    assert np.allclose(to_robot_frame(np.array([[[1.0, 3.0]]]), pose), [[[1.0, 0.0]]])  # 1 m ahead
    assert np.allclose(to_robot_frame(np.array([[[0.0, 2.0]]]), pose), [[[0.0, 1.0]]])  # 1 m to its left


def test_reward_terms_metrics_and_collision():
    env = gym.make(ID, **KIN, episode_steps=300, **CLOSE)
    obs, info = env.reset(seed=3)
    assert info["distance"] == pytest.approx(1.5) and info["in_band"] and info["following_rate"] == 0.0
    assert np.allclose(obs["path"][-1], [1.5, 0.0]) and obs["base"].tolist() == [0.0, 0.0, 0.0]
    in_band = 0
    for _ in range(300):
        obs, reward, term, trunc, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
        terms = [info[f"reward_{name}"] for name in ("band", "facing", "smoothness", "collision")]
        assert reward == pytest.approx(sum(terms), abs=1e-12)
        assert info["reward_band"] == (pytest.approx(1.0) if info["in_band"] else info["reward_band"])
        assert np.allclose(obs["path"][-1], _robot_frame(info["person_xy"], info["robot_pose"]), atol=1e-5)
        in_band += info["in_band"]
        assert info["following_rate"] == pytest.approx(in_band / 300)
        if term:
            break
    assert term and not trunc and info["collided"] and info["distance"] < 0.5
    assert info["reward_collision"] == -10.0
    with pytest.raises(RuntimeError, match="terminated by a collision"):
        env.step(np.zeros(3, np.float32))
    env.reset(seed=3)  # starts again
    env.close()


def _robot_frame(xy, pose):
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = np.asarray(xy) - pose[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def test_generated_person_walks_a_path():
    """The embedded motion's walking clips get a walking path: the person walks at 0.3-1.2 m/s
    and, like the recordings' subjects, keeps to an area a few metres across."""
    env = gym.make(ID, **KIN, episode_steps=300)
    for seed in range(4):
        _, info = env.reset(seed=seed)
        start = previous = info["person_xy"]
        walked, farthest, steps = 0.0, 0.0, 0
        while steps < 300:  # a robot standing still may be walked into: the episode then ends
            _, _, term, _, info = env.step(np.zeros(3, np.float32))
            walked += np.linalg.norm(info["person_xy"] - previous)
            farthest = max(farthest, np.linalg.norm(info["person_xy"] - start))
            previous, steps = info["person_xy"], steps + 1
            if term:
                break
        assert info["action"] == "walking" and steps > 50
        assert 0.3 < walked / (steps * DT) < 1.2 and 0.5 < farthest < 4.5, (seed, walked, farthest, steps)
    env.close()


def test_keyword_errors():
    for kwargs, match in (
        (dict(max_linear_speed=0.7), r"max_linear_speed must be in \(0.1, 0.55\)"),
        (dict(social_band=(2.0, 1.0)), "safety_radius < social_band"),
        (dict(safety_radius=1.2), "safety_radius < social_band"),
        (dict(reward_weights={"speed": 1.0}), "unknown term 'speed'"),
        (dict(trajectory_forecaster="kalman"), "unknown trajectory forecaster 'kalman'"),
        (dict(observed_s=1.0), "always observed"),
        (dict(path_forecast_len=0), "path_forecast_len must be a positive integer"),
        (dict(socal_band=(1, 2)), "did you mean 'social_band'"),
    ):
        with pytest.raises((ValueError, TypeError), match=match):
            gym.make(ID, **kwargs).reset(seed=0)
    env = gym.make(ID, **KIN)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"NaN or inf: nan at component 2 \(turn\)"):
        env.step(np.array([0.0, 0.0, np.nan]))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.step(np.zeros(12))
    env.close()


@pytest.mark.parametrize("agent_name", ["follow", "forecast_follow"])
def test_followers_back_off_from_an_approaching_person(agent_name):
    """Standing still, the robot is run into; the followers back off and keep the band."""
    from agents.scripted import make_agent

    venv = _vec(8, episode_steps=250, trajectory_forecaster="oracle", motion=Approaching((0.25, 0.3)), **KIN)
    agent = make_agent(agent_name, venv)
    rates, collided = {}, {}
    for who in ("still", agent_name):
        obs, _ = venv.reset(seed=0)
        done, rate, hit = np.zeros(8, bool), np.zeros(8), np.zeros(8, bool)
        for _ in range(250):
            action = np.zeros((8, 3), np.float32) if who == "still" else agent.predict(obs)[0]
            obs, _, term, trunc, info = venv.step(action)
            ended = (term | trunc) & ~done
            rate[ended], hit[ended] = info["following_rate"][ended], info["collided"][ended]
            done |= term | trunc
        rates[who], collided[who] = rate.mean(), hit.sum()
    venv.close()
    assert collided["still"] >= 2 and collided[agent_name] == 0, collided
    assert rates[agent_name] > rates["still"] + 0.2, rates


def test_followers_act_on_single_and_batched_observations():
    from agents.scripted import make_agent

    env = gym.make(ID, **KIN)
    obs, _ = env.reset(seed=0)
    for name in ("follow", "forecast_follow"):
        agent = make_agent(name, env)
        single, _ = agent.predict(obs)
        batched, _ = agent.predict({k: np.stack([v, v]) for k, v in obs.items()})
        assert single.shape == (3,) and batched.shape == (2, 3) and np.array_equal(batched[0], single)
        assert env.action_space.contains(single)
    # the person 1.5 m ahead, at rest: no motion, facing them already
    assert np.allclose(make_agent("follow", env).predict(obs)[0], 0.0, atol=1e-6)
    with pytest.raises(ValueError, match="horizon must be in"):
        make_agent("forecast_follow", env, horizon=30)
    env.close()


def test_render_shows_the_robot_and_the_person():
    env = gym.make(ID, **KIN, render_mode="rgb_array", render_size=(160, 120))
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.5, 0.0, 0.2], np.float32))
    frame = env.render()
    scene = env.unwrapped._scene
    _, seg = scene.render(160, 120, segmentation=True)
    bodies = set(np.unique(seg).tolist())
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert scene.robot.body in bodies and bool(bodies & set(scene.person.body_ids))
    env.close()


@pytest.mark.skipif(not os.environ.get("HRI_H36M_DIR"), reason="needs Human3.6M (HRI_H36M_DIR)")
def test_h36m_walkers_move_and_start_ahead():
    env = gym.make(ID, motion="h36m", subjects=[11], **KIN, episode_steps=100)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert info["action"] in ("walking", "walkingdog", "walkingtogether")
        start = info["person_xy"]
        assert np.allclose(start, [1.5, 0.0])
        for _ in range(100):
            _, _, term, _, info = env.step(np.zeros(3, np.float32))
            if term:
                break
        assert np.linalg.norm(info["person_xy"] - start) > 0.5
    env.close()


def test_follow_eval_pairs_the_rows_episode_by_episode(tmp_path):
    from agents.follow_eval import main, summary

    rows = {
        "ref": {"following_rate": np.array([0.2, 0.4, 0.6]), "collided": np.zeros(3), "return": np.ones(3)},
        "same": {"following_rate": np.array([0.2, 0.4, 0.6]), "collided": np.zeros(3), "return": np.ones(3)},
        "better": {"following_rate": np.array([0.3, 0.6, 0.7]), "collided": np.ones(3), "return": np.ones(3)},
    }
    stats = summary(rows, "ref")
    assert stats["same"]["z"] is None and "paired_diff" not in stats["ref"]
    diff = np.array([0.1, 0.2, 0.1])
    assert stats["better"]["paired_diff"] == pytest.approx(diff.mean())
    assert stats["better"]["paired_se"] == pytest.approx(diff.std(ddof=1) / np.sqrt(3))
    assert stats["better"]["collided"] == 1.0
    out = main(["--motion", "synthetic", "--episodes", "3", "--forecasters", "--out", str(tmp_path / "f.json")])
    assert set(out["summary"]) == {
        "reactive follower",
        "forecast follower, zero_velocity",
        "forecast follower, constant_velocity",
        "forecast follower, oracle",
    }
    per_episode = out["per_episode"]["forecast follower, oracle"]["following_rate"]
    assert len(per_episode) == 3 and all(0.0 <= r <= 1.0 for r in per_episode)
    assert (tmp_path / "f.json").is_file()


def test_make_vec_native_equals_sync_and_does_not_reuse_its_arrays():
    """Gymnasium has no checker for vector envs: what its env checker asks of an env, asked of
    the native vector env, against Gymnasium's own SyncVectorEnv of the single envs."""
    native = _vec(2, episode_steps=20, **KIN)
    sync = gym.make_vec(ID, num_envs=2, vectorization_mode="sync", episode_steps=20, **KIN)
    a, _ = native.reset(seed=4)
    b, _ = sync.reset(seed=4)
    actions = np.random.default_rng(0).uniform(-1, 1, (25, 2, 3)).astype(np.float32)
    previous = a
    for action in actions:
        assert all(np.array_equal(a[k], b[k]) for k in a)
        a, ra, ta, tra, _ = native.step(action)
        b, rb, tb, trb, _ = sync.step(action)
        assert np.array_equal(ra, rb) and np.array_equal(ta, tb) and np.array_equal(tra, trb)
        assert not any(np.shares_memory(a[k], previous[k]) for k in a)
        previous = a
    native.close()
    sync.close()


def test_a_mimicry_agent_on_the_follow_env_is_refused_naming_the_agents_that_fit():
    from agents.scripted import make_agent

    env = gym.make("hri_envs/PepperFollow-v0")
    with pytest.raises(
        ValueError, match=r"plays actions of shape \(12,\).*\(3,\): use one of random, follow, forecast_follow"
    ):
        make_agent("retarget", env)
    obs, _ = env.reset(seed=0)
    action, _ = make_agent("random", env, seed=0).predict(obs)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
    env.close()
    mimic = gym.make("hri_envs/PepperMimic-v0")
    with pytest.raises(ValueError, match=r"agent 'follow' plays actions of shape \(3,\)"):
        make_agent("follow", mimic)
    mimic.close()
