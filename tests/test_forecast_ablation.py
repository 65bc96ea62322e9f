"""examples/forecast_ablation.py on a Ray cluster (``--ray local``) and without the ray package.

The Ray run is a smoke test of the job pipeline, not of the ablation: the generated motion
(``--motion synthetic``, no Human3.6M needed), two PPO arms of one rollout each, one scripted
agent, one evaluation episode per job.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "examples" / "forecast_ablation.py"
ARMS = ("none", "zero_velocity")
# PPO collects one full rollout (n_steps = 64 steps with one env) whatever --timesteps below that.
TINY = [
    "--motion",
    "synthetic",
    "--timesteps",
    "64",
    "--seeds",
    "0",
    "--arms",
    *ARMS,
    "--scripted",
    "random",
    "--n-envs",
    "1",
    "--eval-episodes",
    "1",
    "--eval-freq",
    "0",
    "--checkpoint-freq",
    "0",
]


def _env() -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1"}


def _run(args: list[str], timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=timeout
    )


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "jobs.jsonl").read_text().splitlines()]


def test_ablation_on_a_local_ray_cluster(tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (the optional extra: pip install -e .[ray])")
    out = tmp_path / "ablation"
    args = ["--ray", "local", "--ray-num-cpus", "2", "--out", str(out), *TINY]
    proc = _run(args)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "ray: 3 jobs launched on 2 CPUs" in proc.stdout

    records = _records(out)
    jobs = sorted((r["job"], r.get("arm") or r.get("agent")) for r in records)
    assert jobs == sorted([("scripted", "random")] + [(j, arm) for arm in ARMS for j in ("train", "evaluate")])
    for record in records:
        assert record["returncode"] == 0, record
        # Run by a Ray worker, not by the driver (the script's process) that logged it.
        assert record["ray"]["worker_pid"] != record["driver_pid"]
        assert record["ray"]["node_id"]
    assert len({r["driver_pid"] for r in records}) == 1

    summary = json.loads((out / "results.json").read_text())
    assert summary["motion"] == "synthetic"
    rows = {r["arm"]: r for r in summary["rows"]}
    assert set(rows) == {*ARMS, "random"}
    for row in rows.values():
        assert math.isfinite(row["mean"]) and math.isfinite(row["std"]), row
    for arm in ARMS:
        # one PPO rollout: agents.train's n_steps (64) for the one env
        assert rows[arm]["seeds"] == [0] and rows[arm]["steps_per_run"] == 64
        assert (out / f"ppo_{arm}" / "seed0" / "eval_s11.json").is_file()
    assert (out / "results.md").is_file() and (out / "learning_curves.png").is_file()

    # Resumed: every job is done, so nothing is launched and nothing is logged again.
    again = _run(args, timeout=120)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "nothing to launch" in again.stdout
    assert again.stdout.count("skip ") == 3
    assert _records(out) == records

    # A failing job is logged and the others go on: seed 1 of `none` holds a finished training run
    # whose model file is garbage, so only its evaluation runs, and fails.
    broken = out / "ppo_none" / "seed1"
    broken.mkdir(parents=True)
    (broken / "model.zip").write_bytes(b"not a zip file")
    (broken / "config.json").write_text(json.dumps({"status": "done"}))
    more = _run(["--ray", "local", "--ray-num-cpus", "2", "--out", str(out), *TINY, "--seeds", "1", "--scripted"])
    assert more.returncode == 0, more.stdout[-3000:] + more.stderr[-3000:]
    new = _records(out)[len(records) :]
    assert sorted((r["job"], r["arm"], r["returncode"] == 0) for r in new) == [
        ("evaluate", "none", False),
        ("evaluate", "zero_velocity", True),
        ("train", "zero_velocity", True),
    ]
    assert not (broken / "eval_s11.json").exists()
    rows = {r["arm"]: r for r in json.loads((out / "results.json").read_text())["rows"]}
    assert rows["zero_velocity"]["seeds"] == [0, 1] and rows["none"]["seeds"] == [0]


# Runs the script as __main__ with ray unimportable (a None entry in sys.modules makes
# `import ray` raise ImportError), whether or not ray is installed here.
_WITHOUT_RAY = (
    "import runpy, sys; sys.modules['ray'] = None; sys.argv = [sys.argv[1], *sys.argv[2:]]; "
    "runpy.run_path(sys.argv[0], run_name='__main__')"
)


def _run_without_ray(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", _WITHOUT_RAY, str(SCRIPT), *args],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_ray_flag_without_ray_installed(tmp_path):
    proc = _run_without_ray(["--ray", "local", "--out", str(tmp_path), *TINY])
    assert proc.returncode == 2, proc.stdout + proc.stderr
    error = proc.stderr.strip().splitlines()[-1]
    assert "error: --ray needs the ray package: pip install -e .[ray]" in error
    assert not (tmp_path / "jobs.jsonl").exists()

    # Without --ray the script never imports it.
    proc = _run_without_ray(["--summarize-only", "--out", str(tmp_path)])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert json.loads((tmp_path / "results.json").read_text())["rows"] == []
