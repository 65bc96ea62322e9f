"""The demonstration's loop (:class:`Demonstration`: PepperBlindMimic-v0's episode in real time,
on any robot backend and person source) and the policy it plays: a scripted agent or a trained
model with the settings of the env it was trained on (:func:`load_model`, :func:`build_settings`;
a residual model over its base agent, :class:`ResidualPolicy`). ``python -m agents.demonstrate``
(:mod:`agents.demonstrate`) is its command line.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from hri_envs.motion import FPS
from predictors.cli import UsageError

from .demo_backends import show_perceived
from .residual import BASE_KEY
from .run_dir import CONFIG_NAME, RunConfig, RunConfigError, env_settings, find_model, space_shapes

NEVER_BLIND_S = 1e7


# ----------------------------------------------------------------------------- agent / model
#: The env a config.json without ``env_id`` is taken to describe: the demonstration's own.
DEMO_ENV = "hri_envs/PepperBlindMimic-v0"


def trained_settings(config: RunConfig):
    """The settings of the env a run was trained on, from its config.json (env id, whose
    defaults apply, and kwargs): what its observation and its residual base agent were."""
    return env_settings(config.env_id or DEMO_ENV, config.env_kwargs)


def trained_observation_space(config: RunConfig):
    """The observation a run's model was trained on, rebuilt from its config.json: the model
    zip's own copy of the space is pickled, and is never read."""
    import gymnasium as gym

    settings = trained_settings(config)
    space = settings.observation_space(settings.predictor is not None)
    residual = config.residual_settings()
    if residual and residual["base_in_obs"]:
        space = gym.spaces.Dict({**space.spaces, BASE_KEY: gym.spaces.Box(-1.0, 1.0, (12,), np.float32)})
    return space


class _SpacesOnly:
    """What loading a model asks of its env: the spaces (the demonstration has no gym env)."""

    def __init__(self, observation_space, action_space):
        import gymnasium as gym

        self.env = type("SpacesOnly", (gym.Env,), {})()
        self.env.observation_space, self.env.action_space = observation_space, action_space

    def vec_env(self):
        from stable_baselines3.common.vec_env import DummyVecEnv

        return DummyVecEnv([lambda: self.env])


def load_model(path: str, trust: bool = False) -> tuple[Any, RunConfig]:
    """An SB3 model (any model path of a run: :func:`agents.run_dir.find_model`) and its run
    config (empty without a config.json), read without unpickling anything
    (:mod:`agents.model_files`; ``trust``: ``--trust-model-file``)."""
    import gymnasium as gym

    from .model_files import load_policy

    found = find_model(path)
    if found.note:
        print(found.note, flush=True)
    config = found.config_or_empty
    space = trained_observation_space(config)
    venv = _SpacesOnly(space, gym.spaces.Box(-1.0, 1.0, (12,), np.float32)).vec_env()
    try:
        model = load_policy(found.path, config, venv, None, trust, device="cpu")
    except RunConfigError as exc:  # weights of another shape: say which observation was assumed
        described = found.run.config_path if found.run else found.path.parent / CONFIG_NAME
        raise RunConfigError(
            f"{exc} (on the observation {described} describes, {space_shapes(space)}: was the model trained on it?)"
        ) from None
    return model, config


class ResidualPolicy:
    """A residual model (``agents.train --residual AGENT``) as the loop's policy: its correction
    added to the base agent's action by the rule it was trained with
    (:func:`agents.residual.residual_action`), so a zero correction plays the base agent."""

    def __init__(self, model, base, settings: dict, keys):
        self.model, self.base = model, base
        self.scale, self.base_in_obs = float(settings["scale"]), bool(settings["base_in_obs"])
        self.keys = tuple(k for k in keys if k != BASE_KEY)

    def predict(self, obs: dict, deterministic: bool = True):
        from .residual import residual_action

        base = np.asarray(self.base.predict(obs, deterministic=True)[0], dtype=np.float32)
        seen = {k: obs[k] for k in self.keys}
        if self.base_in_obs:
            seen[BASE_KEY] = base
        correction, _ = self.model.predict(seen, deterministic=deterministic)
        return residual_action(base, correction, self.scale), None


#: env kwargs that shape the observation or the blind belief (the rest of a training config
#: does not matter here).
_OBS_KWARGS = (
    "history_len",
    "forecast_len",
    "representation",
    "mirror",
    "horizon_ms",
    "predictor_history_len",
    "predictor_kwargs",
    "action_labels",
    "blind_continuation",
    "blind_clock",
)


def build_settings(
    predictor: str | None,
    blind_after: float | None,
    steps: int,
    env_kwargs: dict | None = None,
    observed_key: bool = True,
    model_space=None,
):
    """The env settings the loop runs with (PepperBlindMimic-v0's observation and belief), from a
    model's training config and, where it says nothing, from the model's observation space."""
    from hri_envs.envs.settings import EnvSettings

    kwargs = {k: v for k, v in (env_kwargs or {}).items() if k in _OBS_KWARGS}
    kwargs["predictor"] = predictor
    kwargs["episode_steps"] = int(steps)
    if model_space is not None:
        from hri_envs.envs.representation import DIMENSIONS

        spaces = model_space.spaces
        if "history" in spaces and "history_len" not in kwargs:
            n, d = spaces["history"].shape
            kwargs["history_len"] = int(n)
            by_dim = {dim: name for name, dim in DIMENSIONS.items()}
            kwargs.setdefault("representation", by_dim.get(int(d), "pepper"))
        if "forecast" in spaces and "forecast_len" not in kwargs:
            kwargs["forecast_len"] = int(spaces["forecast"].shape[0])
    # "never blind" is an observed prefix longer than any run (the settings want a finite one)
    never = blind_after is None or not math.isfinite(blind_after)
    observed_s = (NEVER_BLIND_S if never else blind_after) if observed_key else None
    return EnvSettings.from_keywords(kwargs, observed_s=observed_s)


# ----------------------------------------------------------------------------- the loop
class Demonstration:
    """PepperBlindMimic-v0's episode, in real time, on any robot backend and any person source.

    The episode is the envs' own engine (:class:`hri_envs.envs.engine.EpisodeEngine`, one
    episode): ``settings`` (:func:`build_settings`) fix the representation, the window sizes and
    the blind phase; ``forecaster`` is the settings' forecaster (or None); the robot backend's
    motors are its motors and the person (:mod:`agents.demo_backends`) its sight. This class
    adds the real-time loop: the policy, the head held for the camera, the log, the GIF frames.
    ``policy`` has SB3's ``predict(obs, deterministic=True)``; ``policy_keys`` are the
    observation keys it takes."""

    def __init__(
        self,
        settings,
        forecaster,
        policy,
        robot,
        person,
        steps: int,
        policy_keys=None,
        settle_s: float = 1.0,
        gif_every: int = 2,
        render: bool = False,
        head=None,
        video=None,
        view=None,
    ):
        from hri_envs.envs.engine import EpisodeEngine

        from .demo_backends import HeldHead

        self.settings, self.forecaster, self.policy, self.robot, self.person = (
            settings,
            forecaster,
            policy,
            robot,
            person,
        )
        self.steps = int(steps)
        self.policy_keys = tuple(policy_keys) if policy_keys is not None else None
        self.gif_every, self.render = int(gif_every), bool(render)
        # the side-by-side video (a VideoWriter): the person's input image beside Pepper, drawn
        # by the sim itself or, for a real robot, by ``view`` (a PepperView)
        self.video, self.view = video, view
        if person.live and forecaster is not None and getattr(forecaster, "privileged", False):
            raise UsageError(
                f"the forecaster {type(forecaster).__name__} is privileged (it reads the replayed "
                "clip's future): it cannot forecast a live person"
            )
        motors = robot.motors(settle_s)
        if head is not None:  # (HeadYaw, HeadPitch) held whatever the policy says: the camera's pose
            motors = HeldHead(motors, head)
        self.engine = EpisodeEngine(settings, 1, forecaster, sight=person)
        self.engine.motors = motors
        self.frames: list[np.ndarray] = []
        self.log: dict[str, list] = {"observed": [], "commanded": [], "measured": [], "reward": [], "time": []}
        self._next_tick: float | None = None

    @property
    def belief(self):
        """The episode's :class:`~hri_envs.envs.episode.ForecastBelief`."""
        return self.engine.belief

    def _observation(self) -> dict:
        obs = {k: v[0] for k, v in self.engine.observation().items()}
        if self.policy_keys is not None:
            obs = {k: obs[k] for k in self.policy_keys}
        return obs

    def _show(self) -> None:
        scene = getattr(self.robot, "scene", None)
        if scene is not None:
            self.engine.show(scene)
            show_perceived(scene, self.engine, self.person)

    def _pace(self) -> None:
        """A simulated robot at the real 25 Hz when it is watched (the GUI); a real robot's
        bridge paces its own commands."""
        if not getattr(self.robot, "realtime", False):
            return
        now = time.monotonic()
        self._next_tick = now if self._next_tick is None else self._next_tick
        if self._next_tick > now:
            time.sleep(self._next_tick - now)
        self._next_tick = max(self._next_tick + 1.0 / FPS, time.monotonic() - 1.0 / FPS)

    def run(self) -> dict:
        from hri_envs.envs.engine import check_action

        engine = self.engine
        engine.begin([0], [getattr(self.person, "clip", None)])
        self._show()
        if self.render:
            self.frames.append(self.robot.render())
        start = time.monotonic()
        for step in range(self.steps):
            if self.person.ended:  # the end of a video: what was seen is what is shown
                if step == 0:
                    raise ValueError(
                        f"{getattr(self.person, 'name', 'the person')} ended within the "
                        f"{self.settings.warmup} frames seen before the first step: a longer video is needed"
                    )
                break
            observed = bool(engine.belief.is_observed()[0])
            action, _ = self.policy.predict(self._observation(), deterministic=True)
            action = check_action(np.asarray(action, np.float64).reshape(-1), (12,))
            rewards, _ = engine.step(action[None])
            for key, value in (
                ("observed", observed),
                ("commanded", engine.commanded[0].copy()),
                ("measured", engine.angles[0].copy()),
                ("reward", float(rewards[0])),
                ("time", time.monotonic() - start),
            ):
                self.log[key].append(value)
            self._show()
            if self.render and (step + 1) % self.gif_every == 0:
                self.frames.append(self.robot.render())
            if self.video is not None:
                self._write_video_frame()
            self._pace()
        return self.summary()

    def _write_video_frame(self) -> None:
        from hri_envs.perception.video import side_by_side

        pepper = self.view.render(self.engine, self.person) if self.view is not None else self.robot.render()
        person = self.person.image()
        if person is None:  # no image yet (a camera's first): a grey pane
            person = np.full((pepper.shape[0], pepper.shape[0] * 4 // 3, 3), 96, np.uint8)
        self.video.write(side_by_side(person, pepper))

    def summary(self) -> dict:
        obs = np.asarray(self.log["observed"], dtype=bool)
        rew = np.asarray(self.log["reward"], dtype=np.float64)

        def mean(mask):
            vals = rew[mask]
            vals = vals[np.isfinite(vals)]
            return float(vals.mean()) if len(vals) else float("nan")

        return {
            "steps": int(len(rew)),
            "observed_steps": int(obs.sum()),
            "observed_reward": mean(obs),
            "blind_reward": mean(~obs),
            "command_hz": float(self.robot.command_hz()),
            # a live person has no recorded motion to score the robot against
            "scored": self.engine.truths[0] is not None,
        }


def reward_note(result: dict) -> str | None:
    """Why a reward of the summary is nan, in words (None when both are numbers)."""
    if not result.get("steps"):
        return None
    if not result.get("scored", True):
        return (
            "the rewards are nan: the person is live (a video, a webcam, the camera) and has no recorded "
            "motion to score the robot against; a replayed clip (--source clip) is scored"
        )
    if result["observed_steps"] == 0:
        return "observed_reward is nan: the robot was blind from the first step (--blind-after 0)"
    if result["observed_steps"] == result["steps"]:
        return "blind_reward is nan: the robot was never blinded (--blind-after is not before the end of --duration)"
    return None
