"""Whether a GUI can open here: PyBullet's GUI on a machine without a display exits the
interpreter (no exception), so every path that asks for one checks first."""

from __future__ import annotations

import os
import sys


class NoDisplayError(RuntimeError):
    """A GUI was asked for where no display is available."""


def require_display(what: str = "render_mode='human'", alternative: str = "use 'rgb_array'") -> None:
    """Raise :class:`NoDisplayError` when no X display is reachable (Linux: ``DISPLAY`` unset
    or its server not answering); macOS and Windows always have one."""
    if not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY", "")
    if not display:
        raise NoDisplayError(f"{what} needs a display (DISPLAY is not set); {alternative}")
    if not _x_server_answers(display):
        raise NoDisplayError(f"{what} needs a display (cannot connect to X server {display!r}); {alternative}")


def _x_server_answers(display: str) -> bool:
    """Connect to the X server's socket of ``display`` (":N" or "host:N"), without Xlib."""
    import socket

    host, _, rest = display.rpartition(":")
    try:
        number = int(rest.split(".")[0])
    except ValueError:
        return False
    try:
        if host in ("", "unix"):
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(1.0)
                s.connect(f"/tmp/.X11-unix/X{number}")
        else:
            with socket.create_connection((host, 6000 + number), timeout=1.0):
                pass
    except OSError:
        return False
    return True
