"""Body-only BVH takes (`coopdiff_core.data.bvh`, `coopdiff-convert-bvh`): forward kinematics on small
hand-written files, the 22-joint mapping, units and handedness, the refusals, the .npz the converter writes,
and a few real Bandai Namco takes from ../shared/realdata (skipped when it is absent)."""

import re

import numpy as np
import pytest

from coopdiff_core.body import JOINT, JOINT_NAMES, PARENTS
from coopdiff_core.cli.convert_bvh import main as convert
from coopdiff_core.data import bvh
from coopdiff_core.data.measured import ClipFormatError
from coopdiff_core.skeleton_fit import bone_direction_error_deg, fit_rotations
from coopdiff_core.skeletons import SPINE2_BETWEEN

from .conftest import REALDATA

pytestmark = pytest.mark.integration  # writes and reads files

BANDAI = REALDATA / "bodyonly" / "bandai_namco"

CHAIN = """HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT a
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT b
    {
      OFFSET 0 2 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      End Site
      {
        OFFSET 0 0 1
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.04
0 0 0 0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 0 0 0 0 0 0
0 0 0 0 0 0 90 90 0 0 0 0
"""


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_forward_kinematics_of_a_small_chain(tmp_path):
    skeleton = bvh.parse_bvh(write(tmp_path / "chain.bvh", CHAIN))
    assert skeleton.names == ("root", "a", "b") and skeleton.parents == (-1, 0, 1)
    assert skeleton.frame_time == 0.04 and skeleton.motion.shape == (3, 12)
    world = bvh.forward_kinematics(skeleton)
    np.testing.assert_allclose(world[0], [[0, 0, 0], [1, 0, 0], [1, 2, 0]], atol=1e-12)  # the OFFSETs
    # the root at (1, 2, 3) turned 90 degrees about z: a's offset x -> y, b's offset y -> -x
    np.testing.assert_allclose(world[1], [[1, 2, 3], [1, 3, 3], [-1, 3, 3]], atol=1e-12)
    # a's channels Z then X, intrinsic: R = Rz(90) @ Rx(90) takes b's offset (0, 2, 0) to (0, 0, 2);
    # the other order (Rx @ Rz, or extrinsic) would give (-2, 0, 0)
    np.testing.assert_allclose(world[2], [[0, 0, 0], [1, 0, 0], [1, 0, 2]], atol=1e-12)


def test_position_channels_take_the_place_of_the_offset(tmp_path):
    text = CHAIN.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                         "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    rows = ["0 0 0 0 0 0 1 0 0 0 0 0 0 0 0", "0 0 0 0 0 0 0 5 0 0 0 0 0 0 0", "0 0 0 0 0 0 1 0 0 0 90 0 0 0 0"]
    text = text.split("Frame Time: 0.04\n")[0] + "Frame Time: 0.04\n" + "\n".join(rows) + "\n"
    world = bvh.forward_kinematics(bvh.parse_bvh(write(tmp_path / "chain.bvh", text)))
    np.testing.assert_allclose(world[:, 1], [[1, 0, 0], [0, 5, 0], [1, 0, 0]], atol=1e-12)  # not offset + channels
    np.testing.assert_allclose(world[2, 2], [1, 0, 2], atol=1e-12)  # a's rotation still applies to b


# A Bandai-like 22-joint skeleton standing in a T pose, in the file's axes (x left, y up, z forward), cm.
REST_CM = {
    "joint_Root": (None, (0, 0, 0)), "Hips": ("joint_Root", (0, 93, 0)), "Spine": ("Hips", (0, 15, -1)),
    "Chest": ("Spine", (0, 10, 0)), "Neck": ("Chest", (0, 16, 0)), "Head": ("Neck", (0, 7, 1)),
    **{k: v for s, x in (("L", 1), ("R", -1)) for k, v in {
        f"Shoulder_{s}": ("Chest", (3 * x, 13, 0)), f"UpperArm_{s}": (f"Shoulder_{s}", (12 * x, 0, 0)),
        f"LowerArm_{s}": (f"UpperArm_{s}", (25 * x, 0, 0)), f"Hand_{s}": (f"LowerArm_{s}", (22 * x, 0, 0)),
        f"UpperLeg_{s}": ("Hips", (9 * x, -7, 0)), f"LowerLeg_{s}": (f"UpperLeg_{s}", (0, -40, 0)),
        f"Foot_{s}": (f"LowerLeg_{s}", (0, -41, 0)), f"Toes_{s}": (f"Foot_{s}", (0, -8, 10))}.items()},
}
ORDER = list(REST_CM)  # parents before children; the file lists joints depth first, as below
ROT = "Zrotation Xrotation Yrotation"


def bandai_text(frames=12, scale=1.0, yaw_deg=0.0, rename=None, seed=0) -> str:
    """A take of the skeleton above walking forward 4 cm a frame (turned by yaw about the file's up),
    its knees and arms moving, every joint with Bandai's 6 channels (non-root positions = OFFSETs)."""
    rename = rename or {}
    children = {n: [c for c in ORDER if REST_CM[c][0] == n] for n in ORDER}
    lines, order = ["HIERARCHY"], []

    def block(name, depth):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {rename.get(name, name)}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v * scale:g}' for v in REST_CM[name][1])}")
        lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {ROT}")
        order.append(name)
        for c in children[name]:
            block(c, depth + 1)
        if not children[name]:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 0 0 0", pad + "  }"])
        lines.append(pad + "}")

    block("joint_Root", 0)
    rng = np.random.default_rng(seed)
    yaw = np.radians(yaw_deg)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    for t in range(frames):
        row = []
        for name in order:
            pos = np.array(REST_CM[name][1], dtype=float)
            zxy = np.zeros(3)
            if name == "Hips":
                pos = pos + 4.0 * t * np.array([np.sin(yaw), 0, np.cos(yaw)])
                zxy[2] = yaw_deg
            elif name.startswith(("LowerLeg", "UpperArm", "Spine", "LowerArm")):
                zxy = rng.uniform(-30, 30, 3) * (t > 0)  # frame 0: the rest pose
            row += list(pos * scale) + list(zxy)
        lines.append(" ".join(f"{v:.6f}" for v in row))
    return "\n".join(lines) + "\n"


def rest_position_m(name):
    p = np.zeros(3)
    while name is not None:
        parent, offset = REST_CM[name]
        p, name = p + offset, parent
    return np.array([p[2], p[0], p[1]]) / 100  # (x left, y up, z forward) cm -> (forward, left, up) m


SMPL_OF_BANDAI = {v: k for k, v in bvh.BANDAI_NAMCO.items()}


@pytest.mark.parametrize("scale", [1.0, 0.01, 10.0])  # the same take in cm, m, mm
def test_the_22_joints_map_onto_the_body_in_metres_z_up(tmp_path, scale):
    clip = bvh.read_bvh(write(tmp_path / "walk_001.bvh", bandai_text(scale=scale)))
    assert clip.name == "walk_001" and clip.fps == 30.0 and clip.joints.shape == (12, 22, 3)
    assert clip.source == str(tmp_path / "walk_001.bvh")
    rest = clip.joints[0]
    for bandai_name, smpl_name in SMPL_OF_BANDAI.items():
        np.testing.assert_allclose(rest[JOINT[smpl_name]], rest_position_m(bandai_name), atol=1e-9)
    s1, s2, s3 = (clip.joints[:, JOINT[n]] for n in ("spine1", "spine2", "spine3"))
    np.testing.assert_allclose(s2, s1 + SPINE2_BETWEEN * (s3 - s1), atol=1e-12)
    assert 0 < SPINE2_BETWEEN < 1
    # the file's floor stays the floor, the head above it; the walk goes forward along +x
    assert abs(rest[JOINT["pelvis"], 2] - 0.93) < 1e-9 and rest[JOINT["head"], 2] > 1.3
    np.testing.assert_allclose(clip.joints[-1, 0] - clip.joints[0, 0], [0.44, 0, 0], atol=1e-9)


def bone_lengths(joints):
    return np.stack([np.linalg.norm(joints[:, c] - joints[:, PARENTS[c]], axis=-1) for c in range(1, 22)], axis=1)


def handedness(joints):
    """Per frame: the left hip's, left shoulder's and left wrist's side along the person's left (the facing
    from the pelvis' travel, left = up x forward), and cross(pelvis->left hip, pelvis->spine1) along the facing."""
    travel = joints[-1, 0] - joints[0, 0]
    forward = np.array([travel[0], travel[1], 0.0]) / np.linalg.norm(travel[:2])
    left = np.cross([0.0, 0.0, 1.0], forward)
    sides = [(joints[:, JOINT[f"left_{p}"]] - joints[:, JOINT[f"right_{p}"]]) @ left for p in ("hip", "shoulder", "wrist")]
    pelvis = joints[:, JOINT["pelvis"]]
    normal = np.cross(joints[:, JOINT["left_hip"]] - pelvis, joints[:, JOINT["spine1"]] - pelvis)
    return np.stack(sides + [normal @ forward], axis=1)


@pytest.mark.parametrize("yaw", [0.0, 90.0, -135.0])
def test_the_left_side_is_on_the_persons_left(tmp_path, yaw):
    clip = bvh.read_bvh(write(tmp_path / "walk.bvh", bandai_text(yaw_deg=yaw)))
    assert np.all(handedness(clip.joints) > 0)
    toes = (clip.joints[:, JOINT["left_foot"]] - clip.joints[:, JOINT["left_ankle"]])[0]
    travel = clip.joints[-1, 0] - clip.joints[0, 0]
    assert toes[:2] @ travel[:2] > 0  # the toes point where the person walks
    assert np.isclose(np.linalg.det(bvh.BVH_TO_REP103), 1.0)  # a rotation, no mirror


def test_the_mapped_skeleton_is_rigid_and_fits_the_body_rotations(tmp_path):
    path = write(tmp_path / "walk.bvh", bandai_text(frames=30))
    clip = bvh.read_bvh(path)
    lengths = bone_lengths(clip.joints)
    assert lengths.std(axis=0).max() < 1e-9
    err = bone_direction_error_deg(clip.joints, fit_rotations(clip.joints))
    # single-child bones follow the data exactly; pelvis and spine3 differ by a constant shape difference
    assert np.median(err) < 1e-3 and err.std(axis=0).max() < 1e-3


def good_text():
    return bandai_text(frames=6)


BAD = [
    (lambda t: "just some text\n", "not a BVH file"),
    (lambda t: t.split("MOTION")[0], "no MOTION section"),
    (lambda t: t.replace("JOINT Hand_L", "JOINT Hand_Left"), "missing joint.s. Hand_L of the 22-joint skeleton"),
    (lambda t: t.replace("Frames: 6", "Frames: 7"), "declares 7 frames but holds 6 frame lines"),
    (lambda t: t.rstrip("\n").rsplit(" ", 1)[0] + "\n", r"frame 5 has 131 values, the hierarchy's channels are 132"),
    (lambda t: re.sub(r"(\n[^\n]*\n[^\n]*\n)$", lambda m: m.group(1).replace(" 0.000000", " nan", 1), t),
     r"NaN or inf \(first at frame 4\)"),
    (lambda t: re.sub(r"(\n[^\n]*\n)$", lambda m: m.group(1).replace(" 0.000000", " x", 1), t),
     "frame 5 holds a value that is not a number"),
    (lambda t: t.replace("Frame Time: 0.0333333", "Frame Time: 0"), "frame time 0 s is not positive"),
    (lambda t: t.replace("Frame Time: 0.0333333", "Frame Time: -0.03"), "frame time -0.03 s is not positive"),
    (lambda t: t.replace("CHANNELS 6 Xposition", "CHANNELS 6 Wposition", 1), "are not distinct"),
    (lambda t: t.replace("  }\n}\nMOTION", "  }\nMOTION"), "balanced braces"),
    (lambda t: bandai_text(frames=6, scale=1e4), "cannot tell the units"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_malformed_takes_give_one_line_naming_the_file(tmp_path, capsys, change, message):
    src = tmp_path / "src"
    write(src / "a_good_001.bvh", good_text())
    bad = write(src / "sub" / "z_bad_001.bvh", change(good_text()))
    with pytest.raises(ClipFormatError, match=message):
        bvh.read_bvh(bad)
    with pytest.raises(SystemExit) as exit_:
        convert([str(src), str(tmp_path / "out")])  # the good take is read first
    assert exit_.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(err) == 1 and err[0].startswith(f"error: {bad}: "), err
    assert re.search(message, err[0]), err[0]
    assert not (tmp_path / "out").exists()  # nothing written, not even the good take


def test_missing_file_and_folder(tmp_path, capsys):
    with pytest.raises(ClipFormatError, match="nothing.bvh: cannot read"):
        bvh.read_bvh(tmp_path / "nothing.bvh")
    with pytest.raises(SystemExit) as exit_:
        convert([str(tmp_path / "nothing.bvh"), str(tmp_path / "out")])
    assert exit_.value.code == 2 and "nothing.bvh: no such file or folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as exit_:
        convert([str(tmp_path / "empty"), str(tmp_path / "out")])
    assert exit_.value.code == 2 and "no .bvh files found" in capsys.readouterr().err


def test_the_converter_writes_body_only_npz_and_never_overwrites(tmp_path, capsys):
    src = tmp_path / "src"
    write(src / "one" / "walk_001.bvh", bandai_text(frames=8))
    write(src / "two" / "deeper" / "walk_002.BVH", bandai_text(frames=5, yaw_deg=30))
    out = tmp_path / "out"
    convert([str(src), str(out)])
    assert "wrote 2 take(s), 13 frames" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["walk_001.npz", "walk_002.npz"]  # no temporaries left
    with np.load(out / "walk_001.npz", allow_pickle=False) as data:
        assert sorted(data.files) == ["fps", "joints", "name", "source"]
        assert data["joints"].dtype == np.float32 and data["joints"].shape == (8, 22, 3)
        assert float(data["fps"]) == 30.0 and str(data["name"]) == "walk_001"
        assert str(data["source"]) == str(src / "one" / "walk_001.bvh")
    clip = bvh.load_body_only(out / "walk_001.npz")
    direct = bvh.read_bvh(src / "one" / "walk_001.bvh")
    assert clip.name == direct.name and clip.fps == direct.fps and clip.source == direct.source
    assert clip.joints.dtype == np.float64 and np.abs(clip.joints - direct.joints).max() < 1e-6
    before = (out / "walk_001.npz").read_bytes()
    with pytest.raises(SystemExit) as exit_:
        convert([str(src / "one"), str(out)])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and f"{out / 'walk_001.npz'}: already exists (use --overwrite" in err
    assert (out / "walk_001.npz").read_bytes() == before
    convert([str(src / "one" / "walk_001.bvh"), str(out), "--overwrite"])
    write(src / "three" / "walk_001.bvh", bandai_text(frames=4))
    with pytest.raises(SystemExit) as exit_:
        convert([str(src), str(tmp_path / "out2")])
    assert exit_.value.code == 2 and "same name in different folders: ['walk_001']" in capsys.readouterr().err


GOOD_NPZ = {"joints": np.zeros((4, 22, 3), np.float32), "fps": 30.0, "name": "clip", "source": "x.bvh"}


@pytest.mark.parametrize("changes, message", [
    (None, "not a readable .npz file"),
    ({"source": None}, "not a body-only clip: no source"),
    ({"joints": np.zeros((4, 21, 3), np.float32)}, r"joints has shape \(4, 21, 3\), expected \(frames, 22, 3\)"),
    ({"joints": np.zeros((0, 22, 3), np.float32)}, r"joints has shape \(0, 22, 3\)"),
    ({"joints": np.full((4, 22, 3), np.nan, np.float32)}, "joints are not finite"),
    ({"fps": -30.0}, "fps is .*expected one positive number"),
    ({"fps": np.array([30.0, 30.0])}, "fps is .*expected one positive number"),
    ({"name": np.array([1, 2])}, "name is not a string"),
    ({"source": np.array([{"a": 1}], dtype=object)}, "not a readable .npz file .*allow_pickle"),
])
def test_load_body_only_refuses_bad_files(tmp_path, changes, message):
    path = tmp_path / "clip.npz"
    if changes is None:
        path.write_bytes(b"PK\x03\x04 truncated")
    else:
        arrays = {k: v for k, v in {**GOOD_NPZ, **changes}.items() if v is not None}
        np.savez(path, **arrays)
    with pytest.raises(ClipFormatError, match=f"{re.escape(str(path))}: {message}"):
        bvh.load_body_only(path)
    with pytest.raises(ClipFormatError, match="missing.npz: not a readable .npz file"):
        bvh.load_body_only(tmp_path / "missing.npz")
    np.savez(path, **GOOD_NPZ)
    assert len(bvh.load_body_only(path)) == 4


def test_frame_rate_snaps_printed_frame_times():
    assert bvh.frame_rate(0.0333333) == 30.0 and bvh.frame_rate(1 / 120) == 120.0
    assert bvh.frame_rate(0.0416667) == 24.0 and bvh.frame_rate(0.07) == pytest.approx(14.2857142857)


# ---- the real takes (Bandai Namco Research Motion datasets 1 and 2) ----

@pytest.fixture(scope="module")
def bandai():
    if not (BANDAI / "dataset-1").is_dir():
        pytest.skip(f"Bandai Namco BVH takes not found at {BANDAI}")
    return BANDAI


REAL_TAKES = ("dataset-1/dataset-1_walk_normal_001.bvh", "dataset-1/dataset-1_kick_normal_001.bvh",
              "dataset-2/dataset-2_wave-both-hands_elderly_002.bvh")
# Winter's adult proportions (as coopdiff_core.body's): the hip joints stand at 0.530 of the stature;
# the Bandai Head joint, at the skull's base (6.5 cm above Neck, no head top), near the chin's 0.870
HIP_FRACTION, CHIN_FRACTION = 0.530, 0.870


def test_real_takes(bandai, tmp_path):
    for name in REAL_TAKES:
        path = bandai / name
        skeleton = bvh.parse_bvh(path)
        clip = bvh.read_bvh(path)
        header = int(re.search(r"Frames:\s*(\d+)", path.read_text()).group(1))
        assert len(clip) == header == len(skeleton.motion) and clip.fps == 30.0
        assert bvh.unit_scale(path, skeleton) == 0.01  # centimetres
        # rigid: every bone keeps its OFFSET length on every frame (the position channels repeat the
        # OFFSETs; adding them to the OFFSETs would double the bones)
        lengths = bone_lengths(clip.joints)
        assert lengths.std(axis=0).max() < 1e-3  # < 1 mm
        world_m = bvh.forward_kinematics(skeleton) * 0.01
        for j, p in enumerate(skeleton.parents):
            if p > 0:  # every bone below joint_Root (whose child Hips carries the trajectory)
                length = np.linalg.norm(world_m[:, j] - world_m[:, p], axis=-1)
                assert np.abs(length - np.linalg.norm(skeleton.offsets[j]) * 0.01).max() < 1e-6
        index = {n: i for i, n in enumerate(skeleton.names)}
        mapped = bvh.BANDAI_NAMCO
        for c in range(1, 22):  # the body's bones that are Bandai bones keep the OFFSET lengths
            child, parent = JOINT_NAMES[c], JOINT_NAMES[PARENTS[c]]
            if child in mapped and parent in mapped and \
                    skeleton.parents[index[mapped[child]]] == index[mapped[parent]]:
                offset_m = np.linalg.norm(skeleton.offsets[index[mapped[child]]]) * 0.01
                assert np.abs(lengths[:, c - 1] - offset_m).max() < 1e-6, child
        # a person: hips and head at an adult's heights above the file's floor, the head above the ankles
        z = clip.joints[..., 2]
        hip_height = np.percentile(z[:, [JOINT["left_hip"], JOINT["right_hip"]]].mean(1), 95)
        head_height = np.percentile(z[:, JOINT["head"]], 95)
        assert 1.4 < hip_height / HIP_FRACTION < 2.0 and 1.4 < head_height / CHIN_FRACTION < 2.0
        ankles = z[:, [JOINT["left_ankle"], JOINT["right_ankle"]]].min(axis=1)
        assert np.median(z[:, JOINT["head"]] - ankles) > 1.0 and z[:, [JOINT["left_foot"], JOINT["right_foot"]]].min() > 0
        err = bone_direction_error_deg(clip.joints, fit_rotations(clip.joints))
        assert np.median(err) < 1e-3 and err.std(axis=0).max() < 1e-3  # constant shape differences only
    walk = bvh.read_bvh(bandai / REAL_TAKES[0]).joints
    assert np.all(np.median(handedness(walk), axis=0) > 0) and (handedness(walk)[:, :2] > 0).mean() > 0.95
    convert([str(bandai / REAL_TAKES[0]), str(bandai / REAL_TAKES[2]), str(tmp_path / "out")])
    back = bvh.load_body_only(tmp_path / "out" / "dataset-1_walk_normal_001.npz")
    assert np.abs(back.joints - walk).max() < 1e-5 and back.fps == 30.0
