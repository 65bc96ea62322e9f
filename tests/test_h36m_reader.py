import warnings

import numpy as np
import pytest

from hri_envs.motion import (
    DataNotFoundError,
    H36MDataset,
    MalformedRecordingError,
    MissingRecordingWarning,
    normalization_stats,
    parse_recording,
    resolve_data_dir,
)

from recordings import write_recording


@pytest.fixture()
def small_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("HRI_CACHE_DIR", str(tmp_path / "cache"))
    rng = np.random.default_rng(0)
    root = tmp_path / "h36m"
    write_recording(root / "S1" / "walking_1.txt", rng.normal(size=(40, 99)))
    write_recording(root / "S1" / "walking_2.txt.gz", rng.normal(size=(30, 99)), gz=True)
    write_recording(root / "S1" / "eating_1.txt", rng.normal(size=(20, 99)))
    # eating_2 is missing on purpose.
    return root


def test_reads_txt_and_gz_with_shapes_and_downsampling(small_dir):
    with pytest.warns(MissingRecordingWarning, match="S1/eating_2"):
        ds = H36MDataset(small_dir, subjects=[1], actions=["walking", "eating"])
    assert sorted(ds.keys()) == [(1, "eating", 1), (1, "walking", 1), (1, "walking", 2)]
    assert ds.missing == [(1, "eating", 2)]
    raw = ds.array(1, "walking", 2)
    assert raw.shape == (30, 99) and raw.dtype == np.float32
    clip = ds.clip(1, "walking", 1)
    assert clip.fps == 25 and len(clip) == 20 and clip.action == "walking" and clip.subject == 1
    # The joints are the even rows; the root columns are composed (tests/test_clip.py).
    assert np.array_equal(clip.angles[:, 6:], ds.array(1, "walking", 1)[::2, 6:])


def test_accepts_dataset_subfolder_and_env_var(tmp_path, monkeypatch):
    root = tmp_path / "x"
    write_recording(root / "dataset" / "S5" / "walking_1.txt", np.zeros((3, 99)))
    assert resolve_data_dir(root) == root / "dataset"
    monkeypatch.setenv("HRI_H36M_DIR", str(root))
    assert resolve_data_dir() == root / "dataset"


def test_prefers_txt_over_gz(tmp_path, monkeypatch):
    monkeypatch.setenv("HRI_CACHE_DIR", str(tmp_path / "cache"))
    write_recording(tmp_path / "S1" / "walking_1.txt", np.ones((4, 99)))
    write_recording(tmp_path / "S1" / "walking_1.txt.gz", np.zeros((4, 99)), gz=True)
    ds = H36MDataset(tmp_path, subjects=[1], actions=["walking"], subactions=[1])
    assert ds.array(1, "walking", 1)[0, 0] == 1.0


def test_malformed_file_names_file_and_line(tmp_path):
    path = tmp_path / "S1" / "walking_1.txt"
    write_recording(path, np.zeros((5, 99)))
    lines = path.read_text().splitlines()
    lines[3] = ",".join(lines[3].split(",")[:50])
    path.write_text("\n".join(lines))
    with pytest.raises(MalformedRecordingError, match=r"walking_1\.txt, line 4: expected 99 .* found 50"):
        parse_recording(path)
    lines = path.read_text().splitlines()
    lines[3] = lines[0].replace("0.000000", "abc", 1)
    path.write_text("\n".join(lines))
    with pytest.raises(MalformedRecordingError, match=r"line 4, column 1: 'abc' is not a number"):
        parse_recording(path)


def test_missing_directory_says_how_to_fix(tmp_path, monkeypatch):
    monkeypatch.delenv("HRI_H36M_DIR", raising=False)
    with pytest.raises(DataNotFoundError, match="HRI_H36M_DIR"):
        resolve_data_dir()
    with pytest.raises(DataNotFoundError, match="does not exist"):
        H36MDataset(tmp_path / "nope")


def test_cache_is_used_on_second_load(small_dir, tmp_path):
    from hri_envs.motion.h36m import load_recording

    path = small_dir / "S1" / "walking_1.txt"
    first = load_recording(path)
    cached = list((tmp_path / "cache" / "h36m").glob("*.npy"))
    assert len(cached) == 1
    np.save(cached[0], first * 0 + 7)  # prove the second load reads the cache, not the text
    assert load_recording(path)[0, 0] == 7
    assert load_recording(path, use_cache=False)[0, 0] == first[0, 0]


def test_normalization_stats_rule():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(100, 99))
    a[:, 10] = 3.0  # constant column
    a[:, 20] = 1.0 + 1e-6 * rng.normal(size=100)  # below the 1e-4 std threshold
    st = normalization_stats([a[:60], a[60:]])
    assert set(st.ignored) == {10, 20} and len(st.used) == 97
    assert st.std[10] == 1.0 and np.isclose(st.mean[10], 3.0)
    normed = st.normalize(a)
    assert normed.shape == (100, 97)
    back = st.unnormalize(normed)
    assert np.allclose(back[:, st.used], a[:, st.used])
    assert np.allclose(back[:, 10], 3.0)


def test_real_recording_loads(h36m_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingRecordingWarning)
        ds = H36MDataset(h36m_dir, subjects=[11], actions=["walking", "sittingdown"])
    assert (11, "sittingdown", 1) in ds.missing
    raw = ds.array(11, "walking", 1)
    assert raw.shape == (1637, 99)  # the protocol page's length for S11 walking_1
    assert len(ds.clip(11, "walking", 1)) == 819


def test_missing_recordings_are_one_summary_line_per_directory_and_process(h36m_dir):
    import subprocess
    import sys

    code = "import warnings\nfrom hri_envs.motion import H36MDataset\nfor _ in range(3):\n    H36MDataset(None)\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stderr.splitlines() if "absent" in line]
    assert len(lines) == 1, out.stderr
    assert "recording(s) absent from" in lines[0] and "skipped" in lines[0]
    # two lines: the warning and its source line; no more however many datasets are built
    assert len(out.stderr.strip().splitlines()) <= 2, out.stderr
