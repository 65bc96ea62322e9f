"""Human3.6M-format recordings for the tests (comma-separated 99-column rows), and a data folder
made unreadable."""

import errno
import gzip
import os


def write_recording(path, frames, gz=False, decimals=6):
    """Write (T, 99) ``frames`` to ``path`` as the dataset's text format (gzip with ``gz``)."""
    text = "\n".join(",".join(f"{v:.{decimals}f}" for v in row) for row in frames) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    if gz:
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)


def write_dataset(root, subjects=(1, 11), actions=("walking", "eating"), frames=600, seed=0):
    """A small Human3.6M-layout directory of smooth random recordings (``S<n>/<action>_<sub>.txt``,
    both sub-actions); returns the paths written."""
    import numpy as np

    rng = np.random.default_rng(seed)
    paths = []
    for subject in subjects:
        for action in actions:
            for sub in (1, 2):
                data = np.cumsum(rng.normal(0.0, 0.01, size=(frames, 99)), axis=0)
                data[:, :6] = 0.0  # the root stays put
                path = root / f"S{subject}" / f"{action}_{sub}.txt"
                write_recording(path, data)
                paths.append(path)
    return paths


def corrupt(path, line=5):
    """Replace one value on ``line`` (1-based) of a recording with text that is not a number."""
    lines = path.read_text().splitlines()
    values = lines[line - 1].split(",")
    values[3] = "oops"
    lines[line - 1] = ",".join(values)
    path.write_text("\n".join(lines) + "\n")


def make_unreadable(monkeypatch, folder) -> None:
    """``folder`` as a directory without read and execute permission is to a user (the tests
    may run as root, whom ``chmod`` does not stop): it can be seen, not listed or entered."""
    real_listdir, real_scandir, real_stat = os.listdir, os.scandir, os.stat
    denied = str(folder)

    def refuse(path, inside_only: bool) -> None:
        p = "" if isinstance(path, int) else os.fspath(path)
        if (p == denied and not inside_only) or p.startswith(denied + os.sep):
            raise PermissionError(errno.EACCES, "Permission denied", p)

    def listdir(path="."):
        refuse(path, False)
        return real_listdir(path)

    def scandir(path="."):
        refuse(path, False)
        return real_scandir(path)

    def stat(path, *args, **kwargs):
        refuse(path, True)
        return real_stat(path, *args, **kwargs)

    monkeypatch.setattr(os, "listdir", listdir)
    monkeypatch.setattr(os, "scandir", scandir)
    monkeypatch.setattr(os, "stat", stat)
