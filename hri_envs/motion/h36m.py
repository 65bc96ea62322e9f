"""Reader for the Human3.6M exp-map recordings of the motion-prediction literature.

Layout: ``<root>/S<n>/<action>_<sub>.txt`` (or ``.txt.gz``), one line per 50 Hz frame, 99
comma-separated numbers; ``<root>/dataset/S<n>/...`` is accepted too. The root comes from the
``data_dir`` argument or the ``HRI_H36M_DIR`` environment variable.

Parsed arrays are cached as ``.npy`` files under ``$HRI_CACHE_DIR`` (default
``~/.cache/hri_envs/h36m``), keyed by the file's path, size and modification time, so a
second load is fast. Human3.6M is released for non-commercial research only.
"""

from __future__ import annotations

import gzip
import hashlib
import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write
from .clip import MotionClip

#: The 15 actions in the protocol's order (the one-hot index is the position).
ACTIONS: tuple[str, ...] = (
    "walking",
    "eating",
    "smoking",
    "discussion",
    "directions",
    "greeting",
    "phoning",
    "posing",
    "purchases",
    "sitting",
    "sittingdown",
    "takingphoto",
    "waiting",
    "walkingdog",
    "walkingtogether",
)
ALL_SUBJECTS: tuple[int, ...] = (1, 5, 6, 7, 8, 9, 11)
TRAIN_SUBJECTS: tuple[int, ...] = (1, 6, 7, 8, 9, 11)
TEST_SUBJECT = 5
VALIDATION_SUBJECT = 11
SUBACTIONS: tuple[int, ...] = (1, 2)
RECORDING_FPS = 50  # the exp-map release's rate; clips are served at 25 fps (clip.FPS)

ENV_VAR = "HRI_H36M_DIR"
CACHE_ENV_VAR = "HRI_CACHE_DIR"


class DataNotFoundError(FileNotFoundError):
    """The Human3.6M directory is missing or holds no recordings."""


class DataUnreadableError(DataNotFoundError):
    """The Human3.6M directory, or a subject folder in it, exists but cannot be read."""


class MalformedRecordingError(ValueError):
    """A recording file could not be parsed; the message names the file and line."""


class MissingRecordingWarning(UserWarning):
    """A requested recording is absent from the data directory and was skipped."""


def resolve_data_dir(data_dir: str | os.PathLike | None = None) -> Path:
    """The directory holding ``S<n>/`` folders, from the argument or ``$HRI_H36M_DIR``."""
    raw = data_dir if data_dir is not None else os.environ.get(ENV_VAR)
    how = (
        "Human3.6M is not shipped with hri-envs (non-commercial licence): obtain the exp-map "
        "release used by the motion-prediction literature (folders S1, S5, ..., S11 of "
        "<action>_<sub>.txt files) and pass data_dir=... / --data-dir DIR, or set "
        f"{ENV_VAR}=/path/to/h3.6m. Without it, use motion='synthetic'."
    )
    if raw is None or str(raw) == "":
        raise DataNotFoundError(f"No Human3.6M directory given. {how}")
    root = Path(raw).expanduser()
    if not _is_dir(root):
        raise DataNotFoundError(f"Human3.6M directory {str(root)!r} does not exist. {how}")
    for candidate in (root, root / "dataset"):
        if candidate is root or _is_dir(candidate):
            if any(name.startswith("S") and name[1:2].isdigit() for name in _list_dir(candidate)):
                return candidate
    raise DataNotFoundError(f"{str(root)!r} holds no S<n>/ subject folders. {how}")


def _unreadable(path: Path, exc: OSError) -> DataUnreadableError:
    return DataUnreadableError(
        f"Human3.6M: {str(path)!r} exists but cannot be read ({exc.strerror or exc}): give this user read "
        "and execute permission on it, or pass another data directory"
    )


def _is_dir(path: Path) -> bool:
    try:
        return path.is_dir()
    except PermissionError as exc:  # a parent without execute permission
        raise _unreadable(path, exc) from None


def _list_dir(folder: Path) -> list[str]:
    """The names in ``folder`` ([] when it is absent); :class:`DataUnreadableError` when it
    exists but cannot be listed (a glob would quietly find nothing)."""
    try:
        return os.listdir(folder)
    except (FileNotFoundError, NotADirectoryError):
        return []
    except PermissionError as exc:
        raise _unreadable(folder, exc) from None


def subject_recordings(root: Path, subject: int) -> list[str]:
    """The recording files (``*.txt``, ``*.txt.gz``) of ``S<subject>`` under ``root``."""
    return sorted(n for n in _list_dir(root / f"S{int(subject)}") if n.endswith((".txt", ".txt.gz")))


def subject_root(subject: int, data_dir: str | os.PathLike | None = None) -> Path:
    """The data directory (:func:`resolve_data_dir`) when it holds recordings of ``subject``, else
    a :class:`DataNotFoundError` naming the subject and the directory."""
    root = resolve_data_dir(data_dir)
    if not subject_recordings(root, subject):  # an unreadable folder is its own error, named
        hint = (
            " (subject 5, the test subject, is not in the shared copy; try --subject 11)" if int(subject) == 5 else ""
        )
        raise DataNotFoundError(f"no recordings of subject {int(subject)} in {str(root)!r}{hint}")
    return root


def recording_path(root: Path, subject: int, action: str, subaction: int) -> Path | None:
    """The file of one recording (``.txt`` preferred over ``.txt.gz``), or None if absent."""
    names = set(subject_recordings(root, subject))
    for suffix in (".txt", ".txt.gz"):
        name = f"{action}_{subaction}{suffix}"
        if name in names:
            return root / f"S{subject}" / name
    return None


def check_recordings(paths: Iterable[str | os.PathLike], use_cache: bool = True) -> int:
    """Parse every recording in ``paths`` (through the ``.npy`` cache, so a file already checked
    costs a load), before a run that will read them starts: a bad file is then found at the
    door, as a :class:`MalformedRecordingError` naming the file and the line, rather than at
    whichever episode or batch first draws it. Returns how many were checked."""
    count = 0
    for path in paths:
        load_recording(path, use_cache=use_cache)
        count += 1
    return count


def parse_recording(path: str | os.PathLike) -> np.ndarray:
    """Parse one recording into a (T, 99) float32 array; errors name the file and line."""
    path = Path(path)
    opener = gzip.open if path.name.endswith(".gz") else open
    try:
        with opener(path, "rt") as f:
            text = f.read()
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise MalformedRecordingError(f"{path}: cannot read ({exc})") from exc
    lines = [line for line in text.splitlines()]
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise MalformedRecordingError(f"{path}: the file is empty")
    rows = [line.split(",") for line in lines]
    try:
        data = np.array(rows, dtype=np.float32)
    except ValueError:
        data = None
    if data is None or data.ndim != 2 or data.shape[1] != 99:
        # Slow path only on failure: find the first bad line and say what is wrong with it.
        for number, row in enumerate(rows, start=1):
            if len(row) != 99:
                raise MalformedRecordingError(
                    f"{path}, line {number}: expected 99 comma-separated values, found {len(row)}"
                )
            for col, value in enumerate(row):
                try:
                    float(value)
                except ValueError:
                    raise MalformedRecordingError(
                        f"{path}, line {number}, column {col + 1}: {value.strip()!r} is not a number"
                    ) from None
        raise MalformedRecordingError(f"{path}: could not parse")  # pragma: no cover - unreachable
    if not np.isfinite(data).all():
        number = int(np.argwhere(~np.isfinite(data))[0, 0]) + 1
        raise MalformedRecordingError(f"{path}, line {number}: non-finite value")
    return data


def _cache_dir() -> Path:
    return Path(os.environ.get(CACHE_ENV_VAR, Path.home() / ".cache" / "hri_envs")) / "h36m"


def load_recording(path: str | os.PathLike, use_cache: bool = True) -> np.ndarray:
    """:func:`parse_recording` with the on-disk ``.npy`` cache."""
    path = Path(path).resolve()
    if not use_cache:
        return parse_recording(path)
    try:
        stat = path.stat()
    except OSError as exc:
        raise MalformedRecordingError(f"{path}: cannot read ({exc.strerror or exc})") from None
    key = hashlib.sha1(f"{path}|{stat.st_size}|{stat.st_mtime_ns}".encode()).hexdigest()[:16]
    cached = _cache_dir() / f"{path.parent.name}_{path.name.split('.')[0]}_{key}.npy"
    if cached.is_file():
        try:
            return np.load(cached)
        except (OSError, ValueError):
            pass  # a damaged cache entry is rebuilt below
    data = parse_recording(path)
    try:
        atomic_write(cached, lambda fh: np.save(fh, data))  # concurrent readers never see half a file
    except OSError:
        pass  # a read-only home is no reason to fail
    return data


@dataclass(frozen=True)
class NormalizationStats:
    """Per-column normalisation statistics of the benchmark protocol.

    Attributes:
        mean: (99,) mean of every column over the frames (the protocol: every 50 Hz training frame).
        std: (99,) their standard deviation, with the ignored columns (std < 1e-4) set to 1.
        used: the columns models see and predict (54 on the full training set).
        ignored: the other columns.
    """

    mean: np.ndarray
    std: np.ndarray
    used: np.ndarray
    ignored: np.ndarray

    def normalize(self, angles: np.ndarray) -> np.ndarray:
        """(..., 99) -> (..., len(used)) normalised used columns."""
        return ((angles - self.mean) / self.std)[..., self.used]

    def unnormalize(self, normed: np.ndarray) -> np.ndarray:
        """(..., len(used)) -> (..., 99), ignored columns filled with the training mean."""
        out = np.broadcast_to(self.mean, normed.shape[:-1] + (99,)).astype(np.float64).copy()
        out[..., self.used] = normed * self.std[self.used] + self.mean[self.used]
        return out

    def to_dict(self) -> dict:
        return {k: np.asarray(getattr(self, k)).tolist() for k in ("mean", "std", "used", "ignored")}

    @classmethod
    def from_dict(cls, d: dict) -> NormalizationStats:
        return cls(
            np.asarray(d["mean"], np.float64),
            np.asarray(d["std"], np.float64),
            np.asarray(d["used"], np.int64),
            np.asarray(d["ignored"], np.int64),
        )


def normalization_stats(arrays: Iterable[np.ndarray], std_threshold: float = 1e-4) -> NormalizationStats:
    """Mean and std per column over all frames of ``arrays`` concatenated (use 50 Hz data)."""
    data = np.concatenate([np.asarray(a, dtype=np.float64) for a in arrays], axis=0)
    mean, std = data.mean(axis=0), data.std(axis=0)
    ignored = np.flatnonzero(std < std_threshold)
    used = np.flatnonzero(std >= std_threshold)
    std = std.copy()
    std[ignored] = 1.0
    return NormalizationStats(mean, std, used, ignored)


class H36MDataset:
    """Lazy access to a Human3.6M directory.

    ``H36MDataset(data_dir, subjects=(1, 6), actions=("walking",))`` indexes what exists
    (warning once per absent recording) and parses a recording only when asked for.
    """

    def __init__(
        self,
        data_dir: str | os.PathLike | None = None,
        subjects: Sequence[int] = TRAIN_SUBJECTS,
        actions: Sequence[str] | str = ACTIONS,
        subactions: Sequence[int] = SUBACTIONS,
        use_cache: bool = True,
        warn_missing: bool = True,
    ):
        self.subjects = parse_subjects(subjects)  # before the directory: a bad argument is named first
        self.root = resolve_data_dir(data_dir)
        self.actions = parse_actions(actions)
        self.subactions = tuple(subactions)
        self.use_cache = use_cache
        self.paths: dict[tuple[int, str, int], Path] = {}
        self.missing: list[tuple[int, str, int]] = []
        for s in self.subjects:
            for a in self.actions:
                for sub in self.subactions:
                    path = recording_path(self.root, s, a, sub)
                    if path is None:
                        self.missing.append((s, a, sub))
                    else:
                        self.paths[(s, a, sub)] = path
        if warn_missing and self.missing:
            _warn_missing_once(self.root, self.missing)
        if not self.paths:
            raise DataNotFoundError(
                f"no recordings for subjects {self.subjects} and actions {self.actions} in {self.root}"
            )

    def keys(self) -> list[tuple[int, str, int]]:
        """(subject, action, subaction) of every present recording."""
        return list(self.paths)

    def check(self) -> int:
        """Parse every recording of this dataset now (:func:`check_recordings`); returns how many."""
        return check_recordings(self.paths.values(), self.use_cache)

    def has(self, subject: int, action: str, subaction: int) -> bool:
        return (subject, action, subaction) in self.paths

    def array(self, subject: int, action: str, subaction: int) -> np.ndarray:
        """The raw 50 Hz (T, 99) float32 array of one recording."""
        return _load_cached(str(self.paths[(subject, action, subaction)]), self.use_cache)

    def clip(self, subject: int, action: str, subaction: int, fps: int = 25) -> MotionClip:
        """One recording as a :class:`MotionClip`, downsampled to ``fps`` (25 or 50)."""
        if RECORDING_FPS % fps:
            raise ValueError(f"fps must divide {RECORDING_FPS}, got {fps}")
        path = self.paths[(subject, action, subaction)]
        clip = MotionClip(
            self.array(subject, action, subaction),
            fps=RECORDING_FPS,
            action=action,
            subject=subject,
            subaction=subaction,
            source=f"h36m:{path}",
        )
        return clip.downsample(RECORDING_FPS // fps) if fps != RECORDING_FPS else clip

    def clips(self, fps: int = 25) -> list[MotionClip]:
        return [self.clip(*key, fps=fps) for key in self.keys()]

    def normalization_stats(self) -> NormalizationStats:
        """The protocol's statistics over every 50 Hz frame of this dataset's recordings."""
        return normalization_stats(self.array(*key) for key in self.keys())


_WARNED_MISSING: dict[str, set] = {}


def _warn_missing_once(root: Path, missing: list[tuple[int, str, int]]) -> None:
    """One summary line per data directory and process, naming only recordings not yet reported."""
    seen = _WARNED_MISSING.setdefault(str(root), set())
    new = [m for m in missing if m not in seen]
    if not new:
        return
    seen.update(new)
    names = ", ".join(f"S{s}/{a}_{sub}" for s, a, sub in new[:6]) + (", ..." if len(new) > 6 else "")
    warnings.warn(
        f"Human3.6M: {len(new)} recording(s) absent from {root} and skipped ({names})",
        MissingRecordingWarning,
        stacklevel=3,
    )


def parse_subjects(subjects: Any) -> tuple[int, ...]:
    """Subject numbers (an int or a sequence of ints, each one of Human3.6M's 1, 5, 6, 7, 8, 9, 11)."""
    if isinstance(subjects, (int, np.integer)) and not isinstance(subjects, bool):
        subjects = (subjects,)
    if isinstance(subjects, (str, bytes)) or not hasattr(subjects, "__iter__"):
        raise TypeError(
            f"subjects must be a subject number or a sequence of them, e.g. (11,) or [1, 6], got {subjects!r}"
        )
    out = []
    for s in subjects:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or int(s) not in ALL_SUBJECTS:
            raise ValueError(f"subjects: {s!r} is not a Human3.6M subject (one of {ALL_SUBJECTS})")
        out.append(int(s))
    if not out:
        raise ValueError("subjects is empty")
    return tuple(out)


@lru_cache(maxsize=256)
def _load_cached(path: str, use_cache: bool) -> np.ndarray:
    data = load_recording(path, use_cache=use_cache)
    data.setflags(write=False)  # shared between callers: keep it immutable
    return data


def parse_actions(actions: Sequence[str] | str) -> tuple[str, ...]:
    """ "all", a comma-separated string or a sequence of names -> validated action tuple."""
    if isinstance(actions, str):
        actions = ACTIONS if actions == "all" else [a.strip() for a in actions.split(",") if a.strip()]
    actions = tuple(actions)
    unknown = [a for a in actions if a not in ACTIONS]
    if unknown:
        raise ValueError(f"unknown Human3.6M action(s) {unknown}; known: {', '.join(ACTIONS)}")
    return actions
