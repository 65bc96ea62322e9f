"""``agents.demonstrate``'s usage errors all end the same way: one line with the program's
prefix and exit code 2 (a directory or a negative webcam index as ``--source`` included)."""

from __future__ import annotations

import pytest

from agents import demonstrate
from agents.common import run_command

BASE = ["--robot", "sim", "--agent", "retarget", "--predictor", "none", "--gif", "none"]


def _command(argv: list[str], capsys) -> tuple[int, list[str]]:
    import signal

    previous = signal.getsignal(signal.SIGTERM)
    capsys.readouterr()
    try:
        with pytest.raises(SystemExit) as stop:
            run_command(lambda: demonstrate.main(argv), "agents.demonstrate")
    finally:
        signal.signal(signal.SIGTERM, previous)
    return int(stop.value.code or 0), [line for line in capsys.readouterr().err.splitlines() if line.strip()]


@pytest.mark.parametrize(
    "source, words",
    [
        ("DIR", "a directory, not a video file"),
        ("-1", "a webcam index is 0, 1, ..."),
        ("nothere.mp4", "no such video file"),
    ],
)
def test_a_source_that_is_no_video_or_webcam_is_one_line_and_exit_2(tmp_path, capsys, source, words):
    given = str(tmp_path) if source == "DIR" else str(tmp_path / source) if source.endswith(".mp4") else source
    code, err = _command([*BASE, "--source", given], capsys)
    assert code == 2 and err == [f"agents.demonstrate: error: --source {given}: {words}" + err[0].split(words, 1)[1]]


def test_every_refusal_is_a_usage_error_with_the_prefix(capsys):
    code, err = _command([*BASE, "--duration", "0"], capsys)
    assert (code, err) == (2, ["agents.demonstrate: error: --duration must be positive"])
    code, err = _command([*BASE, "--dry-run"], capsys)
    assert code == 2 and len(err) == 1 and err[0].startswith("agents.demonstrate: error: --dry-run is for a real robot")
