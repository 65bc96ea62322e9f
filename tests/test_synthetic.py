"""The procedural motion generator (hri_envs.motion.synthetic) and the stick-figure drawing.

Every check is numeric: shapes, ranges, smoothness, uprightness and, per action, forward
kinematics of what the body does (wrist above the shoulder while waving, ankles alternating
while walking, ...).
"""

from __future__ import annotations

import numpy as np
import pytest

from hri_envs.motion import forward_kinematics, in_place_joints
from hri_envs.motion.clip import MotionClip
from hri_envs.motion.skeleton import (
    BONES,
    HEAD,
    JOINT_NAMES,
    L_ANKLE,
    L_HIP,
    L_KNEE,
    L_SHOULDER,
    L_WRIST,
    PELVIS,
    R_ANKLE,
    R_HIP,
    R_KNEE,
    R_SHOULDER,
    R_WRIST,
    THORAX,
)
from hri_envs.motion.synthetic import (
    HUMAN_RANGES,
    MAX_COLUMN_ACCEL,
    MAX_COLUMN_RATE,
    SYNTHETIC_ACTIONS,
    SyntheticMotion,
    human_range_arrays,
    neutral_pose,
    synthetic_clip,
)

SEEDS = (0, 1, 2, 3)
ARMS = {"left": (L_SHOULDER, L_WRIST), "right": (R_SHOULDER, R_WRIST)}

_cache: dict = {}


def clip_and_joints(action: str, seed: int, duration: float = 8.0, fps: float = 25.0):
    key = (action, seed, duration, fps)
    if key not in _cache:
        clip = synthetic_clip(action, seed, duration, fps)
        _cache[key] = (clip, in_place_joints(clip.angles))
    return _cache[key]


def rel(joints: np.ndarray, arm: str) -> np.ndarray:
    """Wrist minus shoulder, (T, 3), suite frame (x forward, y left, z up)."""
    shoulder, wrist = ARMS[arm]
    return joints[:, wrist] - joints[:, shoulder]


# ---------------------------------------------------------------------------------------
# The format.


def test_required_actions_are_listed():
    for name in ("walking", "waving", "dancing"):
        assert name in SYNTHETIC_ACTIONS
    assert "pointing" in SYNTHETIC_ACTIONS or "reaching" in SYNTHETIC_ACTIONS
    assert len(set(SYNTHETIC_ACTIONS)) == len(SYNTHETIC_ACTIONS)


def test_unknown_action_names_the_known_ones():
    with pytest.raises(ValueError) as err:
        synthetic_clip("moonwalk", 0)
    for name in SYNTHETIC_ACTIONS:
        assert name in str(err.value)


@pytest.mark.parametrize("action", SYNTHETIC_ACTIONS)
@pytest.mark.parametrize("duration,fps", [(8.0, 25.0), (3.3, 10.0), (2.0, 50.0)])
def test_shape_dtype_and_metadata(action, duration, fps):
    clip = synthetic_clip(action, 7, duration=duration, fps=fps)
    assert isinstance(clip, MotionClip)
    assert clip.angles.shape == (round(duration * fps), 99)
    assert clip.angles.dtype == np.float32
    assert np.isfinite(clip.angles).all()
    assert clip.fps == fps and clip.action == action
    assert clip.subject is None and clip.subaction == 7
    assert clip.source == f"synthetic:{action}:seed=7"


@pytest.mark.parametrize("action", SYNTHETIC_ACTIONS)
def test_deterministic_per_seed_and_seeds_differ(action):
    a = synthetic_clip(action, 3).angles
    b = synthetic_clip(action, 3).angles
    c = synthetic_clip(action, 4).angles
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1
    # The other arguments are part of the key too: a different duration is a new draw.
    d = synthetic_clip(action, 3, duration=9.0).angles[: len(a)]
    assert np.abs(a - d).max() > 0.01


def test_root_columns_stand_in_place():
    for action in SYNTHETIC_ACTIONS:
        assert np.abs(synthetic_clip(action, 0).angles[:, :6]).max() == 0.0


# ---------------------------------------------------------------------------------------
# Human ranges and smoothness.


def test_human_ranges_table_is_complete_and_ordered():
    assert set(HUMAN_RANGES) == set(JOINT_NAMES[1:])
    lo, hi = human_range_arrays()
    assert lo.shape == hi.shape == (99,)
    assert (lo <= hi).all()
    # Hinges: knees and elbows flex only (one negative x component), the rest is fixed.
    for name in ("RightLeg", "LeftLeg", "LeftForeArm", "RightForeArm"):
        (lx, ly, lz), (hx, hy, hz) = HUMAN_RANGES[name]
        assert lx < -2.0 and hx == 0.0 and ly == hy == lz == hz == 0.0
    # The clavicles must be rotated about the forward axis (arms down) in every pose.
    assert HUMAN_RANGES["LeftShoulder"][0][2] > 1.0 and HUMAN_RANGES["RightShoulder"][1][2] < -1.0


@pytest.mark.parametrize("action", SYNTHETIC_ACTIONS)
def test_inside_human_ranges(action):
    lo, hi = human_range_arrays()
    for seed in range(8):
        angles = synthetic_clip(action, seed).angles.astype(np.float64)
        below, above = lo - angles, angles - hi
        worst = np.maximum(below, above).max(axis=0)
        bad = [
            f"{JOINT_NAMES[(c - 3) // 3]}[{'xyz'[(c - 3) % 3]}] by {worst[c]:.3f}" for c in np.flatnonzero(worst > 1e-5)
        ]
        assert not bad, f"{action} seed {seed} leaves HUMAN_RANGES: {bad}"


@pytest.mark.parametrize("action", SYNTHETIC_ACTIONS)
@pytest.mark.parametrize("fps", [25.0, 50.0])
def test_smooth_columns_and_joint_speeds(action, fps):
    for seed in SEEDS:
        clip, joints = clip_and_joints(action, seed, 8.0, fps)
        a = clip.angles[:, 6:].astype(np.float64)
        rate = np.abs(np.diff(a, axis=0)).max() * fps
        accel = np.abs(np.diff(a, n=2, axis=0)).max() * fps**2
        assert rate < MAX_COLUMN_RATE, f"{action} seed {seed}: {rate:.2f} rad/s"
        assert accel < MAX_COLUMN_ACCEL, f"{action} seed {seed}: {accel:.1f} rad/s^2"
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1).max() * fps
        assert speed < 5.0, f"{action} seed {seed}: a joint moves at {speed:.2f} m/s"


@pytest.mark.parametrize("action", SYNTHETIC_ACTIONS)
def test_upright(action):
    for seed in SEEDS:
        _, joints = clip_and_joints(action, seed)
        up = joints[:, HEAD] - joints[:, PELVIS]
        tilt = np.degrees(np.arccos(up[:, 2] / np.linalg.norm(up, axis=1)))
        assert tilt.max() < 20.0, f"{action} seed {seed} leans {tilt.max():.1f} deg"
        # Standing: the head well above the pelvis, the pelvis above the floor.
        assert (joints[:, HEAD, 2] - joints[:, PELVIS, 2]).min() > 0.5
        assert joints[:, PELVIS, 2].min() > 0.75


# ---------------------------------------------------------------------------------------
# Neutral pose.


def test_neutral_pose_has_the_arms_down_at_the_sides():
    pose = neutral_pose()
    assert pose.shape == (99,) and pose.dtype == np.float32
    j = forward_kinematics(pose)
    for shoulder, wrist in ARMS.values():
        assert j[wrist, 2] < j[shoulder, 2] - 0.35  # wrist well below the shoulder
        assert abs(j[wrist, 0] - j[shoulder, 0]) < 0.15  # hanging, not reaching
    assert j[L_WRIST, 1] > 0.15 > -0.15 > j[R_WRIST, 1]  # left hand on the left (+y)
    assert j[L_SHOULDER, 1] > j[R_SHOULDER, 1]
    # Standing straight: the feet under the hips.
    assert abs(j[L_ANKLE, 0]) < 0.05 and abs(j[R_ANKLE, 0]) < 0.05
    # The clavicles do it: without them the all-zero pose has the arms straight up.
    zero = forward_kinematics(np.zeros(99))
    assert zero[L_WRIST, 2] > zero[L_SHOULDER, 2] + 0.4


# ---------------------------------------------------------------------------------------
# The actions do what they are named after.


def test_waving_raises_one_hand_above_the_shoulder_and_waves_side_to_side():
    arms_used = set()
    for seed in range(12):
        _, joints = clip_and_joints("waving", seed)
        height = {arm: rel(joints, arm)[:, 2] for arm in ARMS}
        arm = max(height, key=lambda k: height[k].mean())
        arms_used.add(arm)
        up = height[arm] > 0.05
        if seed >= 4:
            continue
        assert up.mean() > 0.25, f"seed {seed}: the hand is up {up.mean():.0%} of the time"
        # One hand at a time (a seed may switch hands between waves).
        assert (np.minimum(height["left"], height["right"]) < -0.25).all(), f"seed {seed}: both hands up"
        lateral = rel(joints, arm)[up, 1]
        assert np.ptp(lateral) > 0.08
        turns = np.count_nonzero(np.diff(np.sign(np.diff(lateral))) != 0)
        assert turns >= 6, f"seed {seed}: the raised hand changes direction only {turns} times"
    assert arms_used == {"left", "right"}, "the waving arm should vary with the seed"


@pytest.mark.parametrize("action", ["pointing", "reaching"])
def test_pointing_and_reaching_extend_an_arm_forward_then_back(action):
    for seed in SEEDS:
        _, joints = clip_and_joints(action, seed)
        ahead = {arm: rel(joints, arm)[:, 0] > 0.3 for arm in ARMS}
        assert any(a.any() for a in ahead.values()), f"{action} seed {seed}: no wrist gets 0.3 m ahead"
        # The arm of the first gesture, and the frame it first gets there.
        arm = min((k for k in ARMS if ahead[k].any()), key=lambda k: int(np.argmax(ahead[k])))
        fwd = rel(joints, arm)[:, 0]
        first = int(np.argmax(ahead[arm]))
        # From the hanging arm (wrist less than 0.25 m and half the peak ahead), out, and back.
        rest = min(0.25, 0.5 * fwd.max())
        assert fwd[: first + 1].min() < rest and fwd[first:].min() < rest, "...and comes back"
        if action == "pointing":
            assert np.linalg.norm(rel(joints, arm), axis=1).max() > 0.5  # straight arm: 0.53 m
            t = int(np.argmax(fwd))
            assert abs(rel(joints, arm)[t, 2]) < 0.25  # at about shoulder height


def test_walking_alternates_the_legs_and_counter_swings_the_arms():
    for seed in SEEDS:
        _, joints = clip_and_joints("walking", seed)
        left, right = joints[:, L_ANKLE, 0], joints[:, R_ANKLE, 0]
        assert np.corrcoef(left, right)[0, 1] < -0.5
        for ankle in (left, right):
            assert np.percentile(ankle, 95) - np.percentile(ankle, 5) > 0.25
            crossings = np.count_nonzero(np.diff(np.sign(ankle - ankle.mean())) != 0)
            assert crossings >= 8  # at least four strides in 8 s
        for hip, knee, ankle in ((L_HIP, L_KNEE, L_ANKLE), (R_HIP, R_KNEE, R_ANKLE)):
            thigh, shin = joints[:, knee] - joints[:, hip], joints[:, ankle] - joints[:, knee]
            cos = (thigh * shin).sum(1) / np.linalg.norm(thigh, axis=1) / np.linalg.norm(shin, axis=1)
            flexion = np.arccos(np.clip(cos, -1, 1))
            assert flexion.max() > 0.7 and flexion.min() < 0.3
        assert np.corrcoef(rel(joints, "left")[:, 0], right)[0, 1] > 0.3
        assert np.corrcoef(rel(joints, "right")[:, 0], left)[0, 1] > 0.3


def test_dancing_moves_both_arms_a_lot_and_raises_them_sideways():
    for seed in SEEDS:
        _, joints = clip_and_joints("dancing", seed)
        for wrist in (L_WRIST, R_WRIST):
            assert np.linalg.norm(np.ptp(joints[:, wrist], axis=0)) > 0.6
            assert np.linalg.norm(joints[:, wrist].std(axis=0)) > 0.1
        lrel, rrel = rel(joints, "left"), rel(joints, "right")
        assert lrel[:, 2].max() > 0.15 and rrel[:, 2].max() > 0.15
        sideways = (lrel[:, 2] > 0) & (rrel[:, 2] > 0) & (lrel[:, 1] > 0.2) & (rrel[:, 1] < -0.2)
        assert sideways.sum() >= 10, f"seed {seed}: arms up and out on {sideways.sum()} frames"
        # The torso moves with the music too.
        chest = joints[:, THORAX] - joints[:, PELVIS]
        assert np.ptp(chest[:, 1]) > 0.05


def test_idle_keeps_the_arms_down_and_moves_little():
    for seed in SEEDS:
        _, joints = clip_and_joints("idle", seed)
        for arm in ARMS:
            assert rel(joints, arm)[:, 2].max() < -0.35
        assert np.linalg.norm(np.diff(joints, axis=0), axis=-1).max() * 25 < 1.0


# ---------------------------------------------------------------------------------------
# SyntheticMotion.


def test_synthetic_motion_samples_actions_and_seeds_from_the_rng():
    source = SyntheticMotion(duration=4.0, fps=25.0)
    a = [source.sample(np.random.default_rng(5)) for _ in range(2)]
    np.testing.assert_array_equal(a[0].angles, a[1].angles)
    assert a[0].source == a[1].source
    rng = np.random.default_rng(0)
    draws = [source.sample(rng) for _ in range(30)]
    assert all(len(c) == 100 and c.action in SYNTHETIC_ACTIONS for c in draws)
    assert len({c.action for c in draws}) >= 4
    assert len({c.subaction for c in draws}) == 30
    only = SyntheticMotion(actions=("waving",), duration=2.0)
    assert all(only.sample(rng).action == "waving" for _ in range(3))
    with pytest.raises(ValueError):
        SyntheticMotion(actions=("waving", "juggling"))


# ---------------------------------------------------------------------------------------
# Drawing.


def _axes(projection=None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(projection=projection)


def test_draw_skeleton_draws_every_bone_and_colours_sides():
    from matplotlib.colors import to_rgba

    from hri_envs.motion.draw import SIDE_COLORS, draw_skeleton

    joints = forward_kinematics(neutral_pose())
    _, ax = _axes()
    lines = draw_skeleton(ax, joints, color=None, view="front")
    assert len(lines) == len(BONES)
    colours = {to_rgba(line.get_color()) for line in lines}
    assert to_rgba(SIDE_COLORS["left"]) in colours and to_rgba(SIDE_COLORS["right"]) in colours
    lines = draw_skeleton(ax, joints, color="k", view="side", lw=3)
    assert {to_rgba(line.get_color()) for line in lines} == {to_rgba("k")}
    _, ax3 = _axes("3d")
    assert len(draw_skeleton(ax3, joints, view="3d")) == len(BONES)
    with pytest.raises(ValueError):
        draw_skeleton(ax, joints, view="top")


def test_front_view_shows_the_persons_left_on_the_viewers_right():
    from hri_envs.motion.draw import project

    image = project(forward_kinematics(neutral_pose()), "front")
    assert image[L_WRIST, 0] > image[R_WRIST, 0]
    assert image[HEAD, 1] > image[PELVIS, 1]
    side = project(forward_kinematics(neutral_pose()), "side")
    toe = 4
    assert side[toe, 0] > side[R_ANKLE, 0]  # the person faces the image's right


def test_save_clip_gif_writes_an_animation(tmp_path):
    import imageio.v3 as iio

    from hri_envs.motion.draw import save_clip_gif

    clip = synthetic_clip("waving", 0, duration=1.2, fps=25.0)  # 30 frames
    path = save_clip_gif(
        clip, tmp_path / "sub" / "wave.gif", title="wave", view=("front", "side"), stride=3, size=1.5, dpi=40
    )
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 10 and frames.ndim == 4
    assert frames.std(axis=0).max() > 0  # it moves


def test_figure_row_lays_out_one_pose_per_frame():
    from hri_envs.motion.draw import figure_row

    _, joints = clip_and_joints("walking", 0)
    _, ax = _axes()
    figure_row(joints, [0, 5, 10, 15], ax, colors=["k", "k", "tab:red", "tab:red"], labels=list("abcd"))
    assert len(ax.lines) == 4 * len(BONES)
    lo, hi = ax.get_xlim()
    assert hi - lo > 4 * 0.4  # side by side, not on top of each other
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, 3, k + 1) for k in range(3)]
    figure_row(joints, [0, 1, 2], axes, colors=None)
    assert [len(a.lines) for a in axes] == [len(BONES)] * 3
    assert axes[0].get_xlim() == axes[2].get_xlim()
    with pytest.raises(ValueError):
        figure_row(joints, [0, 1], ax, colors=["k"])
