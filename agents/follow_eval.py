"""The followers and PPO policies of ``hri_envs/PepperFollow-v0`` on fixed episodes.

::

    python -m agents.follow_eval [--data-dir DIR] [--subjects 11] [--episodes 100] [--seed S]
        [--horizon H] [--forecasters root:dct_mlp ...] [--ppo RUN_DIR ...] [--out FILE.json] [--plot FILE.png]

Episode ``i`` is the one ``gym.make("hri_envs/PepperFollow-v0", motion="h36m", subjects=...)``
plays after ``reset(seed=S + i)``: every row of the table plays the same episodes, so rows are
compared episode by episode (paired). The rows: the reactive follower (``follow``), the
forecast follower (``forecast_follow`` at ``--horizon``, default the forecast's last frame, 1 s)
with the ``zero_velocity``, ``constant_velocity``, ``--forecasters`` (default the best learned
one, ``root:dct_mlp``) and ``oracle`` trajectory forecasters, and each ``--ppo`` run's ``model.zip`` (deterministic actions; a residual run on
its base agent, as ``agents.evaluate`` plays it). The episodes run in one native vector env
with the kinematic motor model: the base, the person and the reward do not depend on the motor
model (only the head and arms do; ``tests/test_follow.py`` checks that the rewards agree).

Per row: the following rate (steps within the social band over ``episode_steps``), the
collision rate (episodes ended by a collision), the mean return, each with its standard error
over the episodes; per forecast follower and policy, the paired difference of following rate
against the reactive follower, its standard error and their ratio ``z``. Prints a Markdown
table; ``--out`` writes the JSON (per-episode values included), ``--plot`` a PNG.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from predictors.cli import HelpFormatter

ENV_ID = "hri_envs/PepperFollow-v0"


def play(agent, env_kwargs: dict, episodes: int, seed: int, residual: dict | None = None) -> dict[str, np.ndarray]:
    """Per-episode following rate, collision and return of ``agent`` (``predict(obs)``) on
    episodes ``seed .. seed + episodes - 1``."""
    import gymnasium as gym

    venv = gym.make_vec(ENV_ID, num_envs=episodes, vectorization_mode="vector_entry_point", **env_kwargs)
    if residual:
        from .residual import ResidualVectorWrapper

        venv = ResidualVectorWrapper(venv, residual["agent"], residual["scale"], residual["base_in_obs"])
    obs, _ = venv.reset(seed=seed)
    done = np.zeros(episodes, dtype=bool)
    rate, collided, ret = np.zeros(episodes), np.zeros(episodes, dtype=bool), np.zeros(episodes)
    while not done.all():
        action, _ = agent.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = venv.step(action)
        ret += np.where(done, 0.0, reward)
        ended = (terminated | truncated) & ~done
        rate[ended] = info["following_rate"][ended]
        collided[ended] = info["collided"][ended]
        done |= terminated | truncated
    venv.close()
    return {"following_rate": rate, "collided": collided.astype(float), "return": ret}


def _load_ppo(run: Path, env_kwargs: dict):
    import gymnasium as gym
    from stable_baselines3 import PPO

    from predictors.cli import UsageError

    from .model_files import load_model
    from .run_dir import find_model

    found = find_model(run, "--ppo")
    if found.config is None:
        raise UsageError(f"--ppo {run}: no config.json of an agents.train run beside {found.path}")
    if found.note:
        print(found.note, file=sys.stderr)
    env = gym.make(ENV_ID, **env_kwargs)
    model = load_model(PPO, found.path, env, found.config, device="cpu")
    env.close()
    return model, found.config.residual_settings()


def summary(rows: dict[str, dict[str, np.ndarray]], reference: str) -> dict[str, dict[str, float | None]]:
    """Means and standard errors per row; paired following-rate differences against ``reference``."""
    out = {}
    base = rows[reference]["following_rate"]
    for name, values in rows.items():
        n = len(values["following_rate"])
        row: dict[str, float | None] = {}
        for key, v in values.items():
            row[key] = float(v.mean())
            row[f"{key}_se"] = float(v.std(ddof=1) / np.sqrt(n))
        if name != reference:
            diff = values["following_rate"] - base
            mean, se = float(diff.mean()), float(diff.std(ddof=1) / np.sqrt(n))
            row["paired_diff"], row["paired_se"] = mean, se
            # None: the same actions in every episode (a zero-velocity forecast is the reactive target)
            row["z"] = mean / se if se > 0 else None
        out[name] = row
    return out


def table(stats: dict) -> str:
    lines = [
        "| agent | following rate | collision rate | mean return | following rate vs reactive (paired) |",
        "|---|---|---|---|---|",
    ]
    for name, s in stats.items():
        if "paired_diff" not in s:
            paired = "(reference)"
        elif s["z"] is None:
            paired = "identical in every episode"
        else:
            paired = f"{s['paired_diff']:+.3f} ± {s['paired_se']:.3f} (z = {s['z']:.1f})"
        lines.append(
            f"| {name} | {s['following_rate']:.3f} ± {s['following_rate_se']:.3f} | "
            f"{s['collided']:.3f} ± {s['collided_se']:.3f} | {s['return']:.1f} ± {s['return_se']:.1f} | {paired} |"
        )
    return "\n".join(lines)


def plot(stats: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(stats)
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.45 * len(names) + 1.6), sharey=True)
    y = np.arange(len(names))
    for ax, key, title in ((axes[0], "following_rate", "following rate"), (axes[1], "collided", "collision rate")):
        ax.barh(y, [stats[n][key] for n in names], xerr=[stats[n][f"{key}_se"] for n in names], color="#4a7ab0")
        ax.set_title(f"{title} (± 1 s.e.)")
        ax.set_xlim(0, 1)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.follow_eval", description=__doc__.split("\n\n")[0], formatter_class=HelpFormatter
    )
    p.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
    p.add_argument("--motion", default="h36m", choices=("h36m", "synthetic"), help="the person's motion")
    p.add_argument("--subjects", type=int, nargs="+", default=[11], help="Human3.6M subjects of the episodes")
    p.add_argument("--episodes", type=int, default=100, help="episodes per row, the same for every row")
    p.add_argument("--seed", type=int, default=20261222, help="the first episode's seed")
    p.add_argument("--horizon", type=int, default=None, help="the forecast follower's frame (default: the last)")
    p.add_argument(
        "--forecasters", nargs="*", default=["root:dct_mlp"], help="further trajectory forecasters (the learned ones)"
    )
    p.add_argument("--ppo", nargs="*", default=[], help="agents.train run directories (model.zip)")
    p.add_argument("--out", default=None, help="write the results to this JSON file")
    p.add_argument("--plot", default=None, help="write the plot to this PNG file")
    return p


def main(argv=None) -> dict:
    from .common import write_json
    from .envs import ensure_registered
    from .follow import FollowAgent, ForecastFollowAgent

    args = build_parser().parse_args(argv)
    ensure_registered()
    env_kwargs: dict = {"motion": args.motion, "robot_model": "kinematic"}
    if args.motion == "h36m":
        env_kwargs.update(subjects=args.subjects, **({"data_dir": args.data_dir} if args.data_dir else {}))
    rows, seconds = {}, {}
    plan: list[tuple[str, str, str | None]] = [("reactive follower", "follow", None)]
    for forecaster in ["zero_velocity", "constant_velocity", *args.forecasters, "oracle"]:
        plan.append((f"forecast follower, {forecaster}", "forecast_follow", forecaster))
    for label, agent_name, forecaster in plan:
        kwargs = dict(env_kwargs, **({"trajectory_forecaster": forecaster} if forecaster else {}))
        agent = FollowAgent() if agent_name == "follow" else ForecastFollowAgent(horizon=args.horizon)
        start = time.perf_counter()
        rows[label] = play(agent, kwargs, args.episodes, args.seed)
        seconds[label] = round(time.perf_counter() - start, 1)
        print(f"{label}: following rate {rows[label]['following_rate'].mean():.3f}", file=sys.stderr, flush=True)
    for run in args.ppo:
        model, residual = _load_ppo(Path(run), env_kwargs)
        label = f"PPO{' residual on ' + residual['agent'] if residual else ''} ({Path(run).name})"
        start = time.perf_counter()
        rows[label] = play(model, env_kwargs, args.episodes, args.seed, residual)
        seconds[label] = round(time.perf_counter() - start, 1)
        print(f"{label}: following rate {rows[label]['following_rate'].mean():.3f}", file=sys.stderr, flush=True)
    stats = summary(rows, "reactive follower")
    print(table(stats))
    result = {
        "command": " ".join(["python -m agents.follow_eval", *(argv if argv is not None else sys.argv[1:])]),
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "episodes": args.episodes,
        "seeds": [args.seed, args.seed + args.episodes - 1],
        "horizon": args.horizon,
        "summary": stats,
        "seconds": seconds,
        "per_episode": {name: {k: v.tolist() for k, v in values.items()} for name, values in rows.items()},
    }
    if args.out:
        write_json(args.out, result)
    if args.plot:
        plot(stats, args.plot)
    return result


if __name__ == "__main__":
    from agents.common import run_command

    run_command(main, "agents.follow_eval")
