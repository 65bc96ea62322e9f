"""Writing Human3.6M-format recordings for the tests (comma-separated 99-column rows)."""

import gzip


def write_recording(path, frames, gz=False, decimals=6):
    """Write (T, 99) ``frames`` to ``path`` as the dataset's text format (gzip with ``gz``)."""
    text = "\n".join(",".join(f"{v:.{decimals}f}" for v in row) for row in frames) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    if gz:
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
