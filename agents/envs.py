"""What every process that makes an env needs first: the ids registered (``hri_envs``, and
``predictors`` for the trained forecasters), an id checked against them, torch on one thread.

Kept apart from :mod:`agents.common` so that the native vector envs (:mod:`agents.vec_env`),
which :mod:`agents.common` builds on, can use it too.
"""

from __future__ import annotations

from predictors.cli import UsageError


def limit_threads(n: int = 1) -> None:
    """torch on ``n`` threads in this process (a forecaster's GRU otherwise oversubscribes the cores)."""
    import torch

    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


def ensure_registered() -> None:
    """The env ids and the trained forecasters registered in this process (a fresh worker too)."""
    import hri_envs  # noqa: F401  (registers the env ids)

    try:
        import predictors  # noqa: F401  (registers motion_gan / residual_sup)
    except ImportError:  # pragma: no cover
        pass


def check_env_id(env_id: str) -> None:
    """A :class:`predictors.cli.UsageError` naming the registered ids when ``env_id`` is not one of them."""
    import difflib

    import gymnasium as gym

    ensure_registered()
    if env_id not in gym.registry:
        ids = sorted(k for k in gym.registry if k.startswith("hri_envs/"))
        close = difflib.get_close_matches(env_id, ids, n=1)
        raise UsageError(
            f"unknown env id {env_id!r}"
            + (f"; did you mean {close[0]!r}?" if close else "")
            + f" (hri_envs ids: {', '.join(ids)})"
        )


def env_attr(env, name: str, default):
    """An attribute of the (unwrapped) env; for a vector env (SB3's or Gymnasium's), of its first env."""
    if env is None:
        return default
    import gymnasium as gym

    if isinstance(env, gym.vector.VectorEnv):  # a Gymnasium vector env: the native one shows its settings
        value = getattr(env.unwrapped, name, None)
        if value is None and hasattr(env.unwrapped, "get_attr"):  # sync/async: ask the first env
            try:
                value = env.unwrapped.get_attr(name)[0]
            except AttributeError:
                pass
        return default if value is None else value
    if hasattr(env, "get_attr") and hasattr(env, "num_envs"):  # an SB3 VecEnv
        try:
            return env.get_attr(name, indices=[0])[0]
        except AttributeError:
            return default
    return getattr(getattr(env, "unwrapped", env), name, default)
