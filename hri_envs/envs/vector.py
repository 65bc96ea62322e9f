"""Native vector envs: N episodes of one env id stepped together in one process.

``gym.make_vec("hri_envs/PepperMimic-v0", num_envs=N, vectorization_mode="vector_entry_point",
**env_kwargs)`` returns a :class:`PepperHRIVectorEnv` with the single env's observation,
action and reward, episode for episode (the same keywords; env ``i`` of ``reset(seed=s)``
replays what the single env replays after ``reset(seed=s + i)``, as in Gymnasium's
``SyncVectorEnv``). What it batches: one forecaster call for the N episodes per step (the
episode core, :class:`hri_envs.envs.episode.ForecastBelief`), forward kinematics and
retargeting of the N forecasts, the reward, and, with ``robot_model="kinematic"``, the motors
(:class:`hri_envs.robots.pepper_kinematic.KinematicPepper`). With ``robot_model="pybullet"``
(the default, the reference) each episode has its own PyBullet scene, stepped in turn.

Autoreset (``autoreset_mode``): Gymnasium's default ``NEXT_STEP`` (the step after an episode
ends resets that episode and returns its first observation, reward 0, the action ignored), or
``SAME_STEP`` (the ending step already returns the next episode's first observation; the last
one is in ``info["final_obs"]`` and its info in ``info["final_info"]``), which the
Stable-Baselines3 adapter (:class:`agents.vec_env.NativeVecEnv`) uses.

Not batched: ``observation_source="camera"`` (each episode would render its own camera) is
refused; use ``SyncVectorEnv`` / ``AsyncVectorEnv`` for it. ``render_mode="rgb_array"``
renders every episode (a tuple of N frames).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..motion import FPS
from ..motion.sources import make_motion_source
from ..rewards import tracking_reward
from ..robots.base import CONTROLLED_JOINTS
from .anticipate import PepperAnticipateEnv
from .base import EnvSettings, PepperHRIEnv, SettingsAttributes, check_action
from .blind_mimic import PepperBlindMimicEnv
from .episode import ClipTruth, ghost_joints
from .mimic import PepperMimicEnv
from .representation import action_to_angles


class PepperHRIVectorEnv(SettingsAttributes, VectorEnv):
    """N episodes of ``single_env_class`` at once (see the module docstring).

    Args:
        num_envs: N.
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``AutoresetMode.SAME_STEP``
            (or their string values).
        **kwargs: the single env's keywords (its docstring is the spec).
    """

    single_env_class: type[PepperHRIEnv] = PepperHRIEnv

    def __init__(self, num_envs: int = 1, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        mode = _autoreset_mode(autoreset_mode)
        cls = self.single_env_class
        kwargs.setdefault("episode_steps", cls.default_episode_steps)
        self.settings = cfg = EnvSettings(
            default_horizon_ms=cls.default_horizon_ms,
            default_observed_s=cls.default_observed_s,
            render_modes=("rgb_array",),
            **kwargs,
        )
        if cfg.observation_source != "mocap":
            raise ValueError(
                "observation_source='camera' is not batched: use gym.make_vec(..., "
                "vectorization_mode='sync') (or 'async') for camera observations"
            )
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": FPS, "autoreset_mode": mode}
        self.render_mode = cfg.render_mode
        self.motion_source = make_motion_source(
            cfg.motion, data_dir=cfg.data_dir, subjects=cfg.subjects, actions=cfg.actions
        )
        self.forecaster = cfg.make_forecaster()
        self.belief = cfg.make_belief(self.forecaster, self.num_envs)
        self.single_observation_space = cfg.observation_space(self.forecaster is not None)
        self.single_action_space = spaces.Box(-1.0, 1.0, (len(CONTROLLED_JOINTS),), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._adopt(cfg)
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self.clips: list[Any] = [None] * self.num_envs
        self.truths: list[Any] = [None] * self.num_envs  # a ClipTruth per episode once reset
        self._motors: Any = None
        self._scenes: list[Any] = []
        self._render_scene: Any = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    # ------------------------------------------------------------------------------ set-up
    def _build(self) -> None:
        if self._motors is not None:
            return
        if self.robot_model == "kinematic":
            from ..robots.pepper_kinematic import KinematicPepper

            self._motors = KinematicPepper(self.num_envs)
        else:
            from ..sim.scene import Scene

            self._scenes = [Scene(distance=self.settings.distance) for _ in range(self.num_envs)]
            self._motors = _SceneMotors(self._scenes)

    # ------------------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every episode (or those of ``options["reset_mask"]``); ``seed`` an int (env i
        gets ``seed + i``) or one seed per env."""
        self._build()
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) needs one seed per env ({self.num_envs}), got {len(seeds)}")
            for i, s in enumerate(seeds):
                if s is not None:
                    self._rngs[i] = seeding.np_random(int(s))[0]
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool).reshape(self.num_envs)
            if not self._started and not mask.all():
                raise ValueError("the first reset must reset every env (reset_mask all True)")
        rows = np.flatnonzero(mask)
        self._begin(rows)
        self._started = True
        self._needs_reset[rows] = False
        angles, velocities = self._motors.joint_state()
        return self.belief.observation(angles, velocities), self._infos()

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = check_action(actions, self.action_space.shape)
        n = self.num_envs
        resetting = self._needs_reset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        active = ~resetting
        rewards = np.zeros(n, dtype=np.float64)
        terms: dict[str, np.ndarray] = {}
        if active.any():
            self._motors.command(action_to_angles(actions), active)
            angles, _ = self._motors.joint_state()
            t = self.belief.t
            targets = np.stack([tr.targets[ti + self.horizon] for tr, ti in zip(self.truths, t)])
            dirs = np.stack([tr.human_dirs[ti + self.horizon] for tr, ti in zip(self.truths, t)])
            total, terms = tracking_reward(angles, targets, dirs)
            rewards = np.where(active, total, 0.0)
            frames = np.stack([clip.angles[ti + 1] for clip, ti in zip(self.clips, t)])
            encoded = np.stack([tr.encoded[ti + 1] for tr, ti in zip(self.truths, t)])
            self.belief.advance(frames, encoded=encoded)
        truncated = active & (self.belief.step_count >= self.episode_steps)
        terminated = np.zeros(n, dtype=bool)
        infos = self._infos()
        for name, value in terms.items():
            infos[f"reward_{name}"] = np.where(active, value, 0.0)
            infos[f"_reward_{name}"] = active.copy()
        if resetting.any():
            self._begin(np.flatnonzero(resetting))
            infos = self._merge_infos(infos, self._infos(), resetting)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and truncated.any():
            angles, velocities = self._motors.joint_state()
            final_obs = self.belief.observation(angles, velocities)
            infos["final_obs"] = np.array(
                [{k: v[i] for k, v in final_obs.items()} if truncated[i] else None for i in range(n)], dtype=object
            )
            infos["_final_obs"] = truncated.copy()
            infos["final_info"] = {k: v for k, v in infos.items() if not k.startswith("final")}
            infos["_final_info"] = truncated.copy()
            self._begin(np.flatnonzero(truncated))
            infos = self._merge_infos(infos, self._infos(), truncated)
        else:
            self._needs_reset = truncated | terminated
        angles, velocities = self._motors.joint_state()
        obs = self.belief.observation(angles, velocities)
        return obs, rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        return tuple(self._render_one(i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        for scene in self._scenes:
            scene.close()
        if self._render_scene is not None:
            self._render_scene.close()
            self._render_scene = None
        self._scenes, self._motors = [], None

    # ------------------------------------------------------------------------------ internals
    def _begin(self, rows: np.ndarray | list[int]) -> None:
        """New clips for episodes ``rows``: truth, belief, robots on their first targets."""
        if len(rows) == 0:
            return
        t = self.warmup - 1
        seen, encoded, labels, clips = [], [], [], []
        for r in rows:
            clip = self.motion_source.sample(self._rngs[r], self.clip_frames)
            if len(clip) < self.clip_frames:
                raise ValueError(f"motion source gave a clip of {len(clip)} frames, need {self.clip_frames}")
            truth = ClipTruth.compute(clip.angles, self.representation, self.mirror)
            self.clips[r], self.truths[r] = clip, truth
            seen.append(clip.angles[: t + 1])
            encoded.append(truth.encoded[: t + 1])
            labels.append(self.settings.label(clip))
            clips.append(clip)
        self.belief.begin(rows, np.stack(seen), np.stack(encoded), labels=labels, clips=clips)
        first = np.stack([self.truths[r].targets[t + self.horizon] for r in rows])
        self._motors.reset_pose(first, rows)

    def _infos(self) -> dict[str, Any]:
        t = self.belief.t
        everyone = np.ones(self.num_envs, dtype=bool)
        return {
            "frame": t.copy(),
            "_frame": everyone.copy(),
            "observed": self.belief.is_observed(),
            "_observed": everyone.copy(),
            "action": np.array([c.action for c in self.clips], dtype=object),
            "_action": everyone.copy(),
            "target_angles": np.stack([tr.targets[ti + self.horizon] for tr, ti in zip(self.truths, t)]),
            "_target_angles": everyone.copy(),
        }

    @staticmethod
    def _merge_infos(infos: dict, fresh: dict, rows: np.ndarray) -> dict:
        """Rows ``rows`` of ``infos`` replaced by the newly begun episodes' ``fresh`` infos."""
        for key, value in fresh.items():
            if key.startswith("_"):
                continue
            merged = np.array(infos[key], copy=True)
            merged[rows] = value[rows]
            infos[key] = merged
        return infos

    def _render_one(self, i: int) -> np.ndarray:
        if self.robot_model == "pybullet":
            scene = self._scenes[i]
        else:
            if self._render_scene is None:
                from ..sim.scene import Scene

                self._render_scene = Scene(
                    distance=self.settings.distance, ghost=self.settings.render_forecast and self.forecaster is not None
                )
            scene = self._render_scene
            scene.robot.reset_pose(self._motors.q[i])
        t = int(self.belief.t[i])
        truth = self.truths[i]
        scene.set_person(truth.actor_joints[t])
        if scene.ghost is not None and self.belief.forecast is not None:
            scene.set_ghost(ghost_joints(self.belief.forecast[i, -1], truth.actor_rot[t], truth.actor_pos[t]))
        return scene.render(*self.settings.render_size)


def _autoreset_mode(value) -> AutoresetMode:
    """An AutoresetMode from the enum, its value ("SameStep") or its name ("same_step")."""
    if isinstance(value, str):
        key = value.replace("_", "").lower()
        value = next((m for m in AutoresetMode if m.value.lower() == key), value)
    if value not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(
            f"autoreset_mode={value!r}: expected AutoresetMode.NEXT_STEP or SAME_STEP ('next_step' or 'same_step')"
        )
    return value


class _SceneMotors:
    """N PyBullet scenes' Pepper motors behind the batched motor interface."""

    def __init__(self, scenes):
        self.scenes = scenes

    def reset_pose(self, angles: np.ndarray, rows) -> None:
        for k, r in enumerate(np.atleast_1d(rows)):
            self.scenes[r].robot.reset_pose(angles[k])

    def command(self, angles: np.ndarray, active: np.ndarray | None = None) -> None:
        for i, scene in enumerate(self.scenes):
            if active is None or active[i]:
                scene.robot.command(angles[i])
                scene.step_physics()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = [scene.robot.joint_state() for scene in self.scenes]
        return np.stack([s[0] for s in states]), np.stack([s[1] for s in states])


class PepperMimicVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperMimic-v0``, N at once (:class:`~hri_envs.envs.mimic.PepperMimicEnv`)."""

    single_env_class = PepperMimicEnv


class PepperAnticipateVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperAnticipate-v0``, N at once (:class:`~hri_envs.envs.anticipate.PepperAnticipateEnv`)."""

    single_env_class = PepperAnticipateEnv


class PepperBlindMimicVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperBlindMimic-v0``, N at once (:class:`~hri_envs.envs.blind_mimic.PepperBlindMimicEnv`)."""

    single_env_class = PepperBlindMimicEnv
