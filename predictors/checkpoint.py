"""Atomic checkpoints for the predictors' training runs, and the shipped-weights format.

``save_checkpoint(path, payload)`` writes the file whole (:func:`hri_envs.files.atomic_write`:
a kill never leaves a half-written checkpoint). ``load_checkpoint(path)`` raises
:class:`CheckpointError` (a ValueError) naming the file when it is missing, truncated or not
a checkpoint of this package; :func:`check_config` raises it when a checkpoint was written
for another configuration.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import torch

from hri_envs.files import atomic_write

#: The ``format`` field of every file written here.
FORMAT = "hri_envs.predictors.checkpoint/1"
WEIGHTS_FORMAT = "hri_envs.predictors.weights/1"


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupted, of another format or of another configuration."""


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any], fmt: str = FORMAT) -> Path:
    """Write ``payload`` (plus ``format``) atomically to ``path``; returns the path."""
    path = Path(path)
    data = dict(payload)
    data["format"] = fmt
    # serialised in memory first: a full disk is then an OSError naming the file (torch's zip
    # writer would turn it into a RuntimeError), and the previous file stays as it was
    buffer = io.BytesIO()
    torch.save(data, buffer)
    try:
        return atomic_write(path, lambda fh: fh.write(buffer.getbuffer()))
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None


def load_checkpoint(
    path: str | os.PathLike,
    formats: tuple[str, ...] = (FORMAT, WEIGHTS_FORMAT),
    map_location: str | torch.device = "cpu",
) -> dict[str, Any]:
    """Load a file written by :func:`save_checkpoint`; :class:`CheckpointError` otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # truncated zip, random bytes, pickle error, ...
        raise CheckpointError(
            f"checkpoint {str(path)!r} is corrupted or not a torch checkpoint "
            f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"
        ) from exc
    if not isinstance(data, dict) or data.get("format") not in formats:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise CheckpointError(
            f"{str(path)!r} is not a predictor checkpoint of format {' or '.join(formats)} (found {got!r})"
        )
    return data


def check_config(
    path: str | os.PathLike, saved: dict[str, Any], expected: dict[str, Any], keys: tuple[str, ...] | None = None
) -> None:
    """Raise :class:`CheckpointError` when ``saved`` and ``expected`` differ on ``keys``
    (default: every key of ``expected``), naming the differing fields."""
    keys = tuple(expected) if keys is None else keys
    diff = [
        (k, saved.get(k, "<absent>"), expected.get(k, "<absent>"))
        for k in keys
        if saved.get(k, "<absent>") != expected.get(k, "<absent>")
    ]
    if diff:
        desc = ", ".join(f"{k}: checkpoint {a!r} vs expected {b!r}" for k, a, b in diff)
        raise CheckpointError(f"checkpoint {str(path)!r} was written for another configuration ({desc})")


#: What an exported (shipped) weights file keeps from a training checkpoint.
EXPORT_KEYS = (
    "model",
    "config",
    "stats",
    "generator",
    "iteration",
    "best",
    "train_seconds",
    "train_subjects",
    "val_subject",
)


def export_weights(src: str | os.PathLike, dst: str | os.PathLike, max_bytes: int = 10 * 1024 * 1024) -> Path:
    """Strip a training checkpoint to the generator, config and statistics (no optimiser or
    discriminator state) and write it atomically to ``dst``; refuses files over ``max_bytes``."""
    data = load_checkpoint(src, formats=(FORMAT, WEIGHTS_FORMAT))
    missing = [k for k in ("model", "config", "stats", "generator") if k not in data]
    if missing:
        raise CheckpointError(f"checkpoint {str(src)!r} lacks {missing}; not a generator checkpoint")
    out = {k: data[k] for k in EXPORT_KEYS if k in data}
    out["generator"] = {k: v.detach().to("cpu", torch.float32).clone() for k, v in data["generator"].items()}
    path = save_checkpoint(dst, out, fmt=WEIGHTS_FORMAT)
    size = path.stat().st_size
    if size > max_bytes:
        path.unlink()
        raise CheckpointError(
            f"exported weights would be {size / 2**20:.1f} MiB, over the {max_bytes / 2**20:.0f} MiB limit"
        )
    return path


def _main(argv=None) -> int:
    import argparse
    import sys

    from .cli import HelpFormatter

    p = argparse.ArgumentParser(prog="python -m predictors.checkpoint", formatter_class=HelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser(
        "export",
        help="training checkpoint -> shipped weights (generator, config, stats)",
        formatter_class=HelpFormatter,
    )
    e.add_argument("src", help="a training checkpoint (RUN_DIR/best.pt)")
    e.add_argument("dst", help="the weights file to write")
    args = p.parse_args(argv)
    try:
        path = export_weights(args.src, args.dst)
    except CheckpointError as exc:
        print(f"predictors.checkpoint: error: {exc}", file=sys.stderr)
        return 2
    data = load_checkpoint(path)
    print(
        f"wrote {path} ({path.stat().st_size / 2**20:.2f} MiB; {data['model']}, config {data['config']['name']}, "
        f"iteration {data.get('iteration')}, best {data.get('best')})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
