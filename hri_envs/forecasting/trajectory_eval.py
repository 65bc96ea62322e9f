"""The trajectory forecasters' error on Human3.6M: ADE and FDE at 0.4 s and 1 s.

::

    python -m hri_envs.forecasting.trajectory_eval [--data-dir DIR] [--subject 11]
        [--actions walking walkingdog walkingtogether | all] [--stride 10]
        [--forecasters zero_velocity constant_velocity root:dct_mlp ...] [--out FILE.json]

Windows: in every recording of the subject and actions at 25 fps, every ``stride`` frames, the
floor path (:func:`hri_envs.motion.ground_path`) up to frame ``t`` (and the 50 exp-map frames up
to it, for ``root:`` forecasters) against the true path at ``t+1..t+25``. ADE at a horizon is
the mean distance (m) between forecast and truth over the frames up to it, FDE the distance at
it; 0.4 s is frame 10 and 1 s frame 25. One line per forecaster, then the JSON (``--out``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from ..motion import H36MDataset, ground_path, integrate_root
from .trajectory import RootState, make_trajectory_forecaster

HISTORY, HORIZON = 50, 25
HORIZONS = {"0.4s": 10, "1s": 25}
DEFAULT_FORECASTERS = (
    "zero_velocity",
    "constant_velocity",
    "root:constant_velocity",
    "root:dct_mlp",
    "root:motion_gan",
    "root:residual_sup",
)


def windows(data_dir, subject: int, actions, stride: int) -> dict[str, np.ndarray]:
    """Every window of the subject's recordings: ``path`` (W, 50, 2), ``future`` (W, 25, 2),
    ``frames`` (W, 50, 99) and the root state at each window's last frame."""
    actions = "all" if list(actions) == ["all"] else list(actions)
    dataset = H36MDataset(data_dir, subjects=[int(subject)], actions=actions, warn_missing=False)
    out: dict[str, list] = {k: [] for k in ("path", "future", "frames", "rotation", "position", "to_world", "key")}
    for key in dataset.keys():
        angles = dataset.clip(*key, fps=25).angles
        path3, _, upright = ground_path(angles, return_frame=True)
        rotation, position = integrate_root(angles)
        for t in range(HISTORY - 1, len(angles) - HORIZON, int(stride)):
            out["path"].append(path3[t - HISTORY + 1 : t + 1, :2])
            out["future"].append(path3[t + 1 : t + 1 + HORIZON, :2])
            out["frames"].append(angles[t - HISTORY + 1 : t + 1])
            out["rotation"].append(rotation[t])
            out["position"].append(position[t])
            out["to_world"].append(upright[:2])
            out["key"].append("_".join(str(k) for k in key))
    return {k: np.asarray(v) for k, v in out.items()}


def errors(forecast: np.ndarray, future: np.ndarray) -> dict[str, float]:
    """ADE and FDE (m) at each of :data:`HORIZONS`, over the windows."""
    distance = np.linalg.norm(forecast - future, axis=-1)  # (W, 25)
    out = {}
    for name, k in HORIZONS.items():
        out[f"ade_{name}"] = float(distance[:, :k].mean())
        out[f"fde_{name}"] = float(distance[:, k - 1].mean())
    return out


def evaluate(forecaster, data: dict[str, np.ndarray], batch: int = 256) -> np.ndarray:
    """(W, 25, 2) the forecaster's paths for every window."""
    root = RootState(data["rotation"], data["position"], data["to_world"], np.zeros((len(data["path"]), 2)))
    parts = []
    for start in range(0, len(data["path"]), batch):
        rows = slice(start, start + batch)
        part = RootState(root.rotation[rows], root.position[rows], root.to_world[rows], root.offset[rows])
        parts.append(
            forecaster.predict(
                data["path"][rows], HORIZON, frames=data["frames"][rows], root=part, future=data["future"][rows]
            )
        )
    return np.concatenate(parts)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(
        prog="python -m hri_envs.forecasting.trajectory_eval", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--data-dir", default=None, help="Human3.6M root (default: $HRI_H36M_DIR)")
    p.add_argument("--subject", type=int, default=11)
    p.add_argument("--actions", nargs="+", default=["walking", "walkingdog", "walkingtogether"])
    p.add_argument("--stride", type=int, default=10)
    p.add_argument("--forecasters", nargs="+", default=list(DEFAULT_FORECASTERS))
    p.add_argument("--out", default=None, help="write the results as JSON here")
    args = p.parse_args(argv)
    data = windows(args.data_dir, args.subject, args.actions, args.stride)
    results = {"subject": args.subject, "actions": args.actions, "windows": int(len(data["path"])), "forecasters": {}}
    for name in args.forecasters:
        try:
            import predictors  # noqa: F401  (registers the learned forecasters when installed)
        except ImportError:
            pass
        forecaster = make_trajectory_forecaster(name)
        start = time.perf_counter()
        scores = errors(evaluate(forecaster, data), data["future"])
        scores["seconds"] = round(time.perf_counter() - start, 2)
        results["forecasters"][name] = scores
        print(name, " ".join(f"{k}={v:.3f}" for k, v in scores.items()), flush=True)
    results["command"] = " ".join(["python -m hri_envs.forecasting.trajectory_eval", *sys.argv[1:]])
    if args.out:
        from ..files import atomic_write_text

        atomic_write_text(args.out, json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
