"""examples/forecast_ablation.py on a Ray cluster (``--ray local``) and without the ray package.

The Ray run is a smoke test of the job pipeline, not of the ablation: the generated motion
(``--motion synthetic``, no Human3.6M needed), two PPO arms of one rollout each, one scripted
agent, one evaluation episode per job.
"""

import ipaddress
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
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


@pytest.mark.slow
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


def _listening(root_pid: int) -> list[tuple[str, str]]:
    """(process name, local address) of every TCP socket listening in ``root_pid`` or its
    descendants, from /proc (Linux): the processes of a cluster its driver started."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    pids = {root_pid}
    while True:
        more = {pid for pid, parent in parents.items() if parent in pids} - pids
        if not more:
            break
        pids |= more
    inodes = {}
    for pid in pids:
        try:
            name = (Path("/proc") / str(pid) / "comm").read_text().strip()
            for fd in (Path("/proc") / str(pid) / "fd").iterdir():
                link = os.readlink(fd)
                if link.startswith("socket:["):
                    inodes[link[8:-1]] = name
        except OSError:
            continue
    found = []
    for table in ("tcp", "tcp6"):
        for line in (Path("/proc/net") / table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A" or fields[9] not in inodes:  # 0A: LISTEN
                continue
            hex_ip, hex_port = fields[1].split(":")
            # /proc writes the address as 32-bit words in host (little-endian) order.
            raw = b"".join(bytes.fromhex(hex_ip[i : i + 8])[::-1] for i in range(0, len(hex_ip), 8))
            found.append((inodes[fields[9]], f"{ipaddress.ip_address(raw)}:{int(hex_port, 16)}"))
    return found


def _is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address.rsplit(":", 1)[0])
    return (ip.ipv4_mapped or ip).is_loopback if ip.version == 6 else ip.is_loopback


def _probe_local_cluster() -> None:
    """In a fresh interpreter, as the script runs: start the cluster ``--ray local`` starts and
    print as JSON what it exposes and whether clients without its token get in."""
    import argparse
    import importlib.util

    spec = importlib.util.spec_from_file_location("forecast_ablation", SCRIPT)
    ablation = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ablation)
    ray = ablation.import_ray(argparse.ArgumentParser(), local=True)

    def pid():
        return os.getpid()

    with ablation.ray_cluster(ray, "local", num_cpus=1) as context:
        worker = ray.get(ray.remote(pid).remote())  # a worker's own gRPC port listens as well
        token = Path(os.environ["RAY_AUTH_TOKEN_PATH"])
        gcs = context.address_info["gcs_address"]
        result = {
            "gcs": gcs,
            "worker": worker,
            "listening": _listening(os.getpid()),
            "modes": [oct(token.stat().st_mode & 0o777), oct(token.parent.stat().st_mode & 0o777)],
            "token_chars": len(token.read_text()),
        }
        bare = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
        clients = {
            "no token": {**bare, "RAY_AUTH_MODE": "disabled"},
            "a wrong token": {**bare, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": "0" * 64},
            # Ray's default: token mode with ~/.ray/auth_token, which a plain ray.init() uses.
            "the default token": bare,
        }
        connect = f"import ray; ray.init(address={gcs!r}); print('CONNECTED', ray.cluster_resources())"
        for label, env in clients.items():
            proc = subprocess.run([sys.executable, "-c", connect], env=env, capture_output=True, text=True, timeout=60)
            result[label] = {"rc": proc.returncode, "out": proc.stdout[-500:], "err": proc.stderr[-500:]}
    result["token_dir_left"] = token.parent.exists()
    result["auth_env_left"] = sorted(k for k in os.environ if k.startswith("RAY_AUTH"))
    print("RESULT " + json.dumps(result), flush=True)


DEFAULT_TOKEN = "1" * 64


@pytest.mark.slow
def test_local_ray_cluster_listens_on_loopback_only_and_needs_its_token(tmp_path):
    """A plain ``ray.init()`` listens on every interface (``*:PORT``) and takes any client that
    holds the user's ~/.ray/auth_token (about 10 s: one cluster start, three refused clients)."""
    pytest.importorskip("ray", reason="ray is not installed (the optional extra: pip install -e .[ray])")
    if not Path("/proc/net/tcp").is_file():
        pytest.skip("the listening sockets are read from /proc/net (Linux only)")
    # A home of its own, holding a default token as Ray's first plain ray.init() leaves one.
    home = tmp_path / "home"
    (home / ".ray").mkdir(parents=True)
    (home / ".ray" / "auth_token").write_text(DEFAULT_TOKEN)
    (home / ".ray" / "auth_token").chmod(0o600)
    proc = subprocess.run(
        [sys.executable, "-c", "import test_forecast_ablation as t; t._probe_local_cluster()"],
        cwd=Path(__file__).parent,
        env={**_env(), "HOME": str(home)},
        capture_output=True,
        text=True,
        timeout=90,
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    result = json.loads(lines[-1][len("RESULT ") :])

    listening = result["listening"]
    names = {name for name, _ in listening}
    # The GCS, the raylet (node manager and object manager), the driver's and the worker's servers.
    assert {"gcs_server", "raylet"} <= names and len(listening) >= 5, listening
    gcs_port = result["gcs"].rsplit(":", 1)[1]
    assert any(name == "gcs_server" and address.endswith(":" + gcs_port) for name, address in listening)
    exposed = [(name, address) for name, address in listening if not _is_loopback(address)]
    assert not exposed, f"listening beyond the loopback interface: {exposed}"
    assert _is_loopback(result["gcs"]), result["gcs"]

    for label in ("no token", "a wrong token", "the default token"):
        client = result[label]
        assert client["rc"] != 0 and "CONNECTED" not in client["out"], (label, client)
        assert "Authentication token is missing or incorrect" in client["err"], (label, client)
    assert (home / ".ray" / "auth_token").read_text() == DEFAULT_TOKEN  # neither used nor replaced
    assert result["modes"] == ["0o600", "0o700"] and result["token_chars"] == 64
    assert not result["token_dir_left"] and result["auth_env_left"] == []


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


@pytest.mark.slow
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


@pytest.mark.slow
def test_residual_arms_train_over_the_scripted_agent(tmp_path):
    """--residual trains every arm as a correction of the scripted agent (the arm without a
    forecast corrects retarget), recorded in each run's config."""
    out = tmp_path / "residual"
    curve = ["--eval-freq", "64", "--curve-episodes", "1"]  # one learning-curve point per run
    proc = _run(["--out", str(out), "--residual", "forecast_retarget", *TINY, *curve])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    # each run's own script is scored on the curve's episode, for the gain-over-script curves
    scripts = {r["arm"]: r["cmd"][r["cmd"].index("--agent") + 1] for r in _records(out) if r["job"] == "curve_script"}
    assert scripts == {"none": "retarget", "zero_velocity": "forecast_retarget"}
    for arm in scripts:
        script = json.loads((out / f"residual_{arm}" / "seed0" / "curve_script.json").read_text())
        evals = np.load(out / f"residual_{arm}" / "seed0" / "eval" / "evaluations.npz")["results"]
        assert len(script["episode_rewards"]) == evals.shape[1] == 1
    trains = [r for r in _records(out) if r["job"] == "train"]
    bases = {r["arm"]: r["cmd"][r["cmd"].index("--residual") + 1] for r in trains}
    assert bases == {"none": "retarget", "zero_velocity": "forecast_retarget"}
    for arm, base in bases.items():
        config = json.loads((out / f"residual_{arm}" / "seed0" / "config.json").read_text())
        assert config["residual"]["agent"] == base


@pytest.mark.slow
def test_blind_mimic_plain_and_residual_arms_share_an_out_and_are_paired_with_the_scripts(tmp_path):
    """On BlindMimic the score is the blind part's step reward; plain and residual arms live
    side by side; every row is paired episode by episode against the scripts, and a residual
    run whose learning rate is 0 (its correction stays 0) is the script exactly."""
    out = tmp_path / "blind"
    blind = [*TINY, "--arms", "zero_velocity", "--scripted", "forecast_retarget_zero_velocity", "--eval-episodes", "3"]
    blind += ["--env", "hri_envs/PepperBlindMimic-v0", "--env-kwargs", '{"blind_clock": true}', "--out", str(out)]
    for extra in ([], ["--residual", "forecast_retarget", "--algo-kwargs", '{"learning_rate": 0.0}']):
        proc = _run([*blind, *extra])
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = json.loads((out / "results.json").read_text())
    assert summary["score"] == "blind step reward" and len(summary["commands"]) == 2
    rows = {r["run"]: r for r in summary["rows"]}
    assert set(rows) == {"ppo_zero_velocity", "residual_zero_velocity", "forecast_retarget_zero_velocity"}
    script, residual, plain = (
        rows["forecast_retarget_zero_velocity"],
        rows["residual_zero_velocity"],
        rows["ppo_zero_velocity"],
    )
    config = json.loads((out / "residual_zero_velocity" / "seed0" / "config.json").read_text())
    assert config["env_kwargs"]["blind_clock"] is True and config["algo_kwargs"]["learning_rate"] == 0.0
    assert residual["episodes"] == script["episodes"] and residual["minus_own_script"] == {"mean": 0.0, "se": 0.0}
    assert residual["beats_own_script"] is False and residual["algo_overrides"] == {"learning_rate": 0.0}
    diff = np.array(plain["episodes"]) - np.array(script["episodes"])
    assert plain["minus_own_script"]["mean"] == pytest.approx(diff.mean())
    assert plain["minus_own_script"]["se"] == pytest.approx(diff.std(ddof=1) / np.sqrt(3))
    assert all(0.0 <= v <= 1.0 for v in plain["episodes"])  # step rewards, not episode sums
    table = (out / "results.md").read_text()
    assert "the mean step reward (in [0, 1]) once the person is hidden" in table
    assert "| residual PPO over forecast_retarget (learning_rate 0.0), forecast=zero_velocity |" in table
    # --summary-episodes 2: every row on the first two of the three episodes
    proc = _run(
        ["--summarize-only", "--out", str(out), "--env", "hri_envs/PepperBlindMimic-v0", "--summary-episodes", "2"]
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    first = {r["run"]: r for r in json.loads((out / "results.json").read_text())["rows"]}
    assert first["forecast_retarget_zero_velocity"]["n"] == 2
    assert first["forecast_retarget_zero_velocity"]["episodes"] == script["episodes"][:2]
    assert first["ppo_zero_velocity"]["mean"] == pytest.approx(np.mean(plain["episodes"][:2]))
