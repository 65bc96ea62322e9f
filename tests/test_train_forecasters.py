"""``predictors.train`` and ``predictors.evaluate`` at the edges, on a small generated dataset:
a full disk is one line with the checkpoint whole, a corrupt recording is named before the
first iteration, an unreadable data directory is said as such, the benchmark shows a progress
bar."""

from __future__ import annotations

import errno
import time
from pathlib import Path

import pytest
import torch

from predictors import evaluate as bench, train as train_cli
from predictors.checkpoint import load_checkpoint
from predictors.cli import UsageError, run_cli

from recordings import corrupt, make_unreadable, write_dataset

torch.set_num_threads(1)


@pytest.fixture
def data(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("HRI_CACHE_DIR", str(tmp_path / "cache"))
    root = tmp_path / "h36m"
    write_dataset(root, subjects=(1, 11), actions=("walking", "eating"))
    return root


def _argv(data: Path, out: Path, iterations: int, *extra: str) -> list[str]:
    return [
        "--model",
        "dct_mlp",
        "--data-dir",
        str(data),
        "--out",
        str(out),
        "--iterations",
        str(iterations),
        "--val-every",
        "0",
        "--ckpt-every",
        "1",
        "--batch-size",
        "4",
        "--no-final-eval",
        "--device",
        "cpu",
        *extra,
    ]


def _command(main, argv: list[str], prog: str, capsys) -> tuple[int, list[str]]:
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        run_cli(lambda: main(argv), prog)
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    return int(stop.value.code or 0), err


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_the_checkpoint_stays_whole(data, tmp_path, capsys, monkeypatch):
    import predictors.checkpoint as checkpoint_module

    out = tmp_path / "run"
    assert train_cli.main(_argv(data, out, 2)) == 0
    before = (out / "checkpoint.pt").read_bytes()
    real = checkpoint_module.atomic_write

    class FullDisk:
        """A file on a full disk: every write fails as the kernel says it."""

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    def atomic_write(path, write, text=False):  # the temporary file is on a full disk
        if Path(path).name == "checkpoint.pt":
            write(FullDisk())
        return real(path, write, text)

    monkeypatch.setattr(checkpoint_module, "atomic_write", atomic_write)
    code, err = _command(train_cli.main, _argv(data, out, 4, "--resume"), "predictors.train", capsys)
    monkeypatch.undo()
    # the run's own log (resumed, the bar) and then one line: no traceback
    assert code == 1 and "Traceback" not in "\n".join(err) and [e for e in err if "error" in e] == err[-1:], err
    assert err[-1].startswith(f"predictors.train: error: No space left on device writing {out / 'checkpoint.pt'}")
    assert "--resume" in err[-1]
    assert (out / "checkpoint.pt").read_bytes() == before  # nothing lost
    assert not [p for p in out.iterdir() if ".tmp" in p.name]
    assert train_cli.main(_argv(data, out, 4, "--resume")) == 0
    assert load_checkpoint(out / "checkpoint.pt")["iteration"] == 4


@pytest.mark.slow
def test_a_corrupt_validation_recording_is_named_before_the_first_iteration(data, tmp_path):
    bad = data / "S11" / "eating_2.txt"
    corrupt(bad, line=9)
    out = tmp_path / "run"
    with pytest.raises(UsageError, match=rf"{bad}, line 9, column 4: 'oops' is not a number"):
        train_cli.main(_argv(data, out, 2))
    assert not (out / "checkpoint.pt").exists()


def test_evaluate_says_an_unreadable_subject_folder_is_unreadable(data, monkeypatch, capsys):
    make_unreadable(monkeypatch, data / "S11")
    code = bench.main(["--data-dir", str(data), "--subject", "11", "--predictor", "zero_velocity"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2 and len(err) == 1, err
    assert f"{str(data / 'S11')!r} exists but cannot be read (Permission denied)" in err[0]
    assert "no recordings" not in err[0]


def test_evaluate_shows_a_progress_bar_of_the_actions(data, capsys):
    from hri_envs.forecasting import make

    class Slow:
        """zero_velocity at a second and a bit a call: a benchmark long enough for its bar."""

        name = "slow_zero_velocity"

        def __init__(self):
            self.inner = make("zero_velocity")

        def predict(self, history, horizon, actions=None):
            time.sleep(1.1)
            return self.inner.predict(history, horizon, actions=actions)

    result = bench.evaluate(Slow(), data, subject=11, actions="walking,eating", progress=True)
    err = capsys.readouterr().err
    assert set(result.results) == {"walking", "eating"}
    assert "slow_zero_velocity euler: 100%" in err and "2/2 [" in err and "s/action" in err  # one tick an action
    bench.evaluate(Slow(), data, subject=11, actions="walking")  # the library's default: no bar
    assert "slow_zero_velocity" not in capsys.readouterr().err
    assert bench._parser().parse_args(["--predictor", "x", "--no-progress-bar"]).no_progress_bar
