"""The skeleton benchmark's recordings (Wan et al. 2022, `.data`): the restricted reader, the converter
and its refusals, on hand-made files and on the two real recordings in ../shared/realdata (skipped when
it is absent)."""

import pickle
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from coopdiff_core.body import JOINT
from coopdiff_core.cli.convert_hoi_skeleton import main as convert
from coopdiff_core.data import hoi_skeleton
from coopdiff_core.data.measured import ClipFormatError
from coopdiff_core.io import bags
from coopdiff_core.skeletons import Skeleton

from .test_skeletons import posed_body

pytestmark = pytest.mark.integration


def made_recording(frames: int = 48, seed: int = 0) -> list:
    """A recording as the dataset stores it: y up, 21 joints walking along x, a box's 12 keypoints
    carried along and turning, pose row t for frame t plus one more row."""
    rng = np.random.default_rng(seed)
    z_up = posed_body(seed, frames)  # (T, 22, 3), z up
    z_up = z_up + np.linspace(0, 1, frames)[:, None, None] * np.array([0.8, 0.0, 0.0])
    skeleton = Skeleton("hoi21").from_body(z_up) @ hoi_skeleton.Y_UP_TO_Z_UP  # back to y up
    box = np.array([[x, y, z] for x in (-0.3, 0.3) for y in (0.0, 0.7) for z in (-0.2, 0.2)], dtype=float)
    zero = np.concatenate([box, rng.uniform(-0.2, 0.2, (4, 3)) + [0, 0.35, 0]])
    rotations = Rotation.from_rotvec(np.linspace(0, 0.6, frames + 1)[:, None] * [0, 1, 0])
    translations = np.linspace(0, 1, frames + 1)[:, None] * [0.8, 0.0, 0.0] + [0.5, 0.0, 0.3]
    rotations = rotations * rotations[0].inv()  # the first pose is the identity, as recorded
    translations -= translations[0]
    keypoints = np.einsum("tij,vj->tvi", rotations[:frames].as_matrix(), zero) + translations[:frames, None]
    poses = np.concatenate([translations, rotations.as_quat()], axis=1)
    contact = (np.arange(frames + 1) > frames // 2).astype(float)
    return [[skeleton.reshape(frames, 63).tolist(), contact.tolist(), poses.tolist(), keypoints.reshape(frames, 36).tolist()]]


def write(path, record) -> None:
    path.write_bytes(pickle.dumps(record))


def test_a_recording_comes_back_at_30_fps_with_its_joints_and_keypoints(tmp_path):
    record = made_recording()
    path = tmp_path / "actor1_box_lift_001.data"
    write(path, record)
    seq = hoi_skeleton.read_recording(path)
    assert seq.name == "actor1_box_lift_001" and seq.template.name == "box"
    assert len(seq) == 12 and abs(seq.fps - 30.0) < 1e-9  # every 4th of 48 frames
    joints = np.array(record[0][0]).reshape(-1, 21, 3)[::4] @ hoi_skeleton.Y_UP_TO_Z_UP.T
    keypoints = np.array(record[0][3]).reshape(-1, 12, 3)[::4] @ hoi_skeleton.Y_UP_TO_Z_UP.T
    floor = joints[:, hoi_skeleton.FOOT_JOINTS, 2].min()
    joints[..., 2] -= floor
    keypoints[..., 2] -= floor
    # the 21 joints are kept as recorded, the keypoints are the posed template's first 12 vertices
    np.testing.assert_allclose(Skeleton("hoi21").from_body(seq.joints), joints, atol=1e-9)
    np.testing.assert_allclose(seq.object_vertices()[:, :12], keypoints, atol=1e-9)
    assert len(seq.template.vertices) > 12  # the hull's surface is covered for contacts
    feet = [JOINT["left_foot"], JOINT["right_foot"]]
    assert abs(seq.joints[:, feet, 2].min()) < 1e-9  # the floor under the lowest foot
    phased = hoi_skeleton.read_recording(path, phase=2)
    assert phased.name == "actor1_box_lift_001_phase2"
    np.testing.assert_allclose(Skeleton("hoi21").from_body(phased.joints)[0, :, :2], (
        np.array(record[0][0]).reshape(-1, 21, 3)[2] @ hoi_skeleton.Y_UP_TO_Z_UP.T)[:, :2], atol=1e-9)


def test_the_reader_never_runs_code_from_a_file(tmp_path):
    path = tmp_path / "actor1_box_lift_001.data"
    path.write_bytes(pickle.dumps([[print, [], [], []]]))  # names builtins.print
    with pytest.raises(ClipFormatError, match="builtins.print; only plain lists and numbers are read"):
        hoi_skeleton.load_recording(path)


@pytest.mark.parametrize("change, message", [
    (lambda r: r[0].pop(), "a list of one record of 4 fields"),
    (lambda r: r[0][2].pop(), r"pose has shape \(48, 7\), expected \(49, 7\)"),
    (lambda r: r[0][0][5].__setitem__(3, float("nan")), "joints contains NaN or inf"),
    (lambda r: r[0][2][7].__setitem__(6, 3.0), "object quaternion of norm"),
    (lambda r: r[0][3][2].pop(), "not a rectangular list of numbers"),
])
def test_malformed_recordings_give_one_line_naming_the_file(tmp_path, capsys, change, message):
    record = made_recording()
    change(record)
    path = tmp_path / "src" / "actor1_box_lift_001.data"
    path.parent.mkdir()
    write(path, record)
    with pytest.raises(SystemExit) as exit_:
        convert([str(path.parent), str(tmp_path / "out")])
    assert exit_.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(err) == 1 and str(path) in err[0], err
    assert re.search(message, err[0]), err[0]
    assert not (tmp_path / "out").exists()  # nothing written


def test_truncated_file_and_no_overwrite(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    write(src / "actor1_box_lift_001.data", made_recording())
    convert([str(src), str(tmp_path / "out"), "--all-phases"])
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [f"actor1_box_lift_001_phase{k}" for k in range(4)]
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        convert([str(src), str(tmp_path / "out"), "--all-phases"])
    assert exit_.value.code == 2 and "already exists" in capsys.readouterr().err
    (src / "actor1_box_lift_001.data").write_bytes((src / "actor1_box_lift_001.data").read_bytes()[:500])
    with pytest.raises(SystemExit) as exit_:
        convert([str(src), str(tmp_path / "out2")])
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert exit_.value.code == 2 and len(err) == 1 and "not a readable recording" in err[0]


def test_the_real_recordings(realdata, tmp_path):
    src = realdata / "hoi_skeleton"
    convert([str(src), str(tmp_path / "bags")])
    for name, frames, obj in (("actor5_table_push_001", 439, "table"), ("actor7_chair2_l1s_l_001", 557, "chair2")):
        seq = bags.read_sequence_bag(tmp_path / "bags" / name)
        raw = hoi_skeleton.load_recording(src / f"{name}.data")
        assert len(raw["joints"]) == frames and len(seq) == (frames + 3) // 4 and seq.template.name == obj
        skeleton = raw["joints"][::4] @ hoi_skeleton.Y_UP_TO_Z_UP.T
        keypoints = raw["keypoints"][::4] @ hoi_skeleton.Y_UP_TO_Z_UP.T
        shift = skeleton[:, hoi_skeleton.FOOT_JOINTS, 2].min()
        skeleton[..., 2] -= shift
        keypoints[..., 2] -= shift
        # float32 in the bag; the keypoints through the recorded poses agree to well under a millimetre
        assert np.abs(Skeleton("hoi21").from_body(seq.joints) - skeleton).max() < 1e-5
        assert np.abs(seq.object_vertices()[:, :12] - keypoints).max() < 1e-4
        assert (seq.contact_regions >= 0).any(1).sum() > 0  # the hands reach the object
