"""Native vector envs: N episodes of one env id stepped together in one process.

``gym.make_vec("hri_envs/PepperMimic-v0", num_envs=N, vectorization_mode="vector_entry_point",
**env_kwargs)`` returns a :class:`PepperHRIVectorEnv` with the single env's observation,
action and reward, episode for episode (the same keywords; env ``i`` of ``reset(seed=s)``
replays what the single env replays after ``reset(seed=s + i)``, as in Gymnasium's
``SyncVectorEnv``). The N episodes are one :class:`hri_envs.envs.engine.EpisodeEngine`, the
single env's own engine with N rows; this class adds per-env seeds, reset masks, autoreset and
batched infos. What is batched: one forecaster call for the N episodes per step, forward
kinematics and retargeting of the N forecasts, the reward, and, with
``robot_model="kinematic"``, the motors (:class:`hri_envs.robots.pepper_kinematic.KinematicPepper`).
With ``robot_model="pybullet"`` (the default, the reference) each episode has its own PyBullet
scene, stepped in turn (:class:`hri_envs.robots.pepper_sim.PyBulletMotors`).

Autoreset (``autoreset_mode``): Gymnasium's default ``NEXT_STEP`` (the step after an episode
ends resets that episode and returns its first observation, reward 0, the action ignored), or
``SAME_STEP`` (the ending step already returns the next episode's first observation; the last
one is in ``info["final_obs"]`` and its info in ``info["final_info"]``), which the
Stable-Baselines3 adapter (:class:`agents.vec_env.NativeVecEnv`) uses.

Arguments are checked with errors naming them: ``seed`` (an int, env ``i`` getting ``seed + i``,
or one int or None per env), ``options["reset_mask"]`` (an (N,) bool array), actions (a
non-finite value is reported with its env and joint). A step that raised (a forecaster's
error) leaves the episodes half advanced: the next ``step()`` refuses until ``reset()``.

Not batched: ``observation_source="camera"`` (each episode would render its own camera) is
refused; use ``SyncVectorEnv`` / ``AsyncVectorEnv`` for it. ``render_mode="rgb_array"``
renders every episode (a tuple of N frames).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..motion import FPS
from ..motion.sources import make_motion_source
from .anticipate import PepperAnticipateEnv
from .base import PepperHRIEnv
from .blind_mimic import PepperBlindMimicEnv
from .engine import check_action, check_seed
from .mimic import PepperMimicEnv
from .settings import SettingsView


class PepperHRIVectorEnv(SettingsView, VectorEnv):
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
        self.settings = settings = cls.settings_from(kwargs, render_modes=("rgb_array",))
        if settings.observation_source != "mocap":
            raise ValueError(
                "observation_source='camera' is not batched: use gym.make_vec(..., "
                "vectorization_mode='sync') (or 'async') for camera observations"
            )
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": FPS, "autoreset_mode": mode}
        self.render_mode = settings.render_mode
        motion = make_motion_source(
            settings.motion, data_dir=settings.data_dir, subjects=settings.subjects, actions=settings.actions
        )
        self.engine = cls.engine_class(settings, self.num_envs, settings.make_forecaster(), motion)
        self.single_observation_space = settings.observation_space(self.forecaster is not None)
        self.single_action_space = settings.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._scenes: list[Any] = []
        self._render_scene: Any = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    @property
    def forecaster(self) -> Any:
        return self.engine.forecaster

    @property
    def motion_source(self) -> Any:
        return self.engine.motion_source

    @property
    def belief(self):
        """The N episodes' :class:`~hri_envs.envs.episode.ForecastBelief`."""
        return self.engine.belief

    # ------------------------------------------------------------------------------ set-up
    def _build(self) -> None:
        if self.engine.motors is not None:
            return
        if self.settings.robot_model == "kinematic":
            from ..robots.pepper_kinematic import KinematicPepper

            self.engine.motors = KinematicPepper(self.num_envs)
        else:
            from ..robots.pepper_sim import PyBulletMotors

            make = self.single_env_class.make_scene
            self._scenes = [make(self.settings, ghost=self._ghost()) for _ in range(self.num_envs)]
            self.engine.motors = PyBulletMotors([scene.robot for scene in self._scenes])

    def _ghost(self) -> bool:
        return self.render_mode is not None and self.settings.render_forecast and self.forecaster is not None

    # ------------------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every episode (or those of ``options["reset_mask"]``); ``seed`` an int (env i
        gets ``seed + i``) or one seed per env."""
        seeds = _seeds(seed, self.num_envs)
        mask = _reset_mask(options, self.num_envs)
        if not self.engine.started.all() and not mask.all():
            raise ValueError("the first reset must reset every env (reset_mask all True)")
        rows = np.flatnonzero(mask)
        self._build()
        self.engine.reset(rows, None if seeds is None else [seeds[r] for r in rows])
        self._needs_reset[rows] = False
        return self.engine.observation(), self._infos()

    def step(self, actions: Any):
        engine, n = self.engine, self.num_envs
        resetting = self._needs_reset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        active = ~resetting
        engine.check_steppable(active)
        actions = check_action(
            actions, (n, *(self.single_action_space.shape or ())), self.single_env_class.action_names
        )
        rewards = np.zeros(n, dtype=np.float64)
        terms: dict[str, np.ndarray] = {}
        terminated = np.zeros(n, dtype=bool)
        if active.any():
            rewards, terms = engine.step(actions, active)
            terminated = active & engine.terminated
        truncated = active & (engine.belief.step_count >= self.settings.episode_steps)
        infos = self._infos()
        for name, value in terms.items():
            infos[f"reward_{name}"] = value
            infos[f"_reward_{name}"] = active.copy()
        if resetting.any():
            engine.reset(np.flatnonzero(resetting))
            infos = self._merge_infos(infos, self._infos(), resetting)
        ended = truncated | terminated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            final_obs = engine.observation()
            infos["final_obs"] = np.array(
                [{k: v[i] for k, v in final_obs.items()} if ended[i] else None for i in range(n)], dtype=object
            )
            infos["_final_obs"] = ended.copy()
            infos["final_info"] = {k: v for k, v in infos.items() if not k.startswith("final")}
            infos["_final_info"] = ended.copy()
            engine.reset(np.flatnonzero(ended))
            infos = self._merge_infos(infos, self._infos(), ended)
        else:
            self._needs_reset = ended
        return engine.observation(), rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if not self.engine.started.all():
            raise RuntimeError("call reset() before render()")
        return tuple(self._render_one(i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        self.engine.close()
        for scene in self._scenes:
            scene.close()
        if self._render_scene is not None:
            self._render_scene.close()
            self._render_scene = None
        self._scenes = []

    # ------------------------------------------------------------------------------ internals
    def _infos(self) -> dict[str, Any]:
        infos: dict[str, Any] = {}
        for key, value in self.engine.info().items():
            infos[key] = value
            infos[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return infos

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
        if self.settings.robot_model == "pybullet":
            scene = self._scenes[i]
        else:
            if self._render_scene is None:
                self._render_scene = self.single_env_class.make_scene(self.settings, ghost=self._ghost())
            scene = self._render_scene
        self.engine.show(scene, i, robot=self.settings.robot_model == "kinematic")
        return scene.render(*self.settings.render_size)


def _seeds(seed: Any, n: int) -> list[int | None] | None:
    """``reset(seed=...)`` as one seed (or None) per env: an int gives env i ``seed + i``."""
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        first = check_seed(seed)
        assert first is not None
        return [first + i for i in range(n)]
    if isinstance(seed, (str, bytes)) or not hasattr(seed, "__len__"):
        raise TypeError(
            f"seed must be an int (env i gets seed + i), a sequence of one int or None per env ({n}), "
            f"or None; got {seed!r} ({type(seed).__name__})"
        )
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"reset(seed=...) needs one seed per env ({n}), got {len(seeds)}")
    return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]


def _reset_mask(options: dict | None, n: int) -> np.ndarray:
    """``options["reset_mask"]`` (default: every env) as an (N,) bool array, checked."""
    if not options or "reset_mask" not in options:
        return np.ones(n, dtype=bool)
    mask = np.asarray(options["reset_mask"])
    if mask.dtype != np.bool_ or mask.shape != (n,):
        raise ValueError(
            f"options['reset_mask'] must be an array of {n} bools (one per env), "
            f"got a {mask.dtype} array of shape {mask.shape}"
        )
    return mask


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


class PepperMimicVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperMimic-v0``, N at once (:class:`~hri_envs.envs.mimic.PepperMimicEnv`)."""

    single_env_class = PepperMimicEnv


class PepperAnticipateVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperAnticipate-v0``, N at once (:class:`~hri_envs.envs.anticipate.PepperAnticipateEnv`)."""

    single_env_class = PepperAnticipateEnv


class PepperBlindMimicVectorEnv(PepperHRIVectorEnv):
    """``hri_envs/PepperBlindMimic-v0``, N at once (:class:`~hri_envs.envs.blind_mimic.PepperBlindMimicEnv`)."""

    single_env_class = PepperBlindMimicEnv
