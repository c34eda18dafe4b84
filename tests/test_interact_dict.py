"""The InterAct dict form (`{"data": (T, 526 + 65 n), "objects": [...], ...}`): n objects read from the
column count and the `objects` list, the handled (first) object taken, its template found by name; hand-made
dicts of n = 1, 2 and 3, and the real ParaHome clips in ../shared/realdata (skipped when it is absent)."""

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from coopdiff_core.body import FREE_REST_JOINTS, forward_kinematics
from coopdiff_core.cli.convert_interact import main as convert_interact
from coopdiff_core.data import interact
from coopdiff_core.data.measured import ClipFormatError
from coopdiff_core.io import bags

pytestmark = pytest.mark.integration
FRAMES = 12


def body_columns(frames: int = FRAMES) -> np.ndarray:
    """(frames, 526): a walking rest skeleton at the 22 SMPL bodies' columns of the 52 MJCF bodies."""
    local = np.tile(np.eye(3), (frames, 22, 1, 1))
    pelvis = np.stack([np.linspace(0, 0.3, frames), np.zeros(frames), np.full(frames, 0.95)], axis=1)
    joints, _ = forward_kinematics(local, pelvis, FREE_REST_JOINTS)
    bodies = np.zeros((frames, 52, 3))
    bodies[:, interact.JOINT_INDEX] = joints
    out = np.zeros((frames, interact.DICT_BODY_COLUMNS))
    out[:, 162:318] = bodies.reshape(frames, -1)
    return out


def object_block(position, angle_deg: float, contact: float, frames: int = FRAMES) -> np.ndarray:
    block = np.zeros((frames, interact.DICT_OBJECT_COLUMNS))
    block[:, 0:3] = position
    block[:, 3:7] = Rotation.from_euler("z", angle_deg, degrees=True).as_quat()  # x y z w
    block[:, 12] = contact
    return block


def write_objects(folder, names):
    for name in names:
        (folder / name).mkdir(parents=True)
        trimesh.creation.box(extents=(0.2, 0.3, 0.4)).export(folder / name / f"{name}.obj")
    return folder


def write_dict_clip(path, names, blocks, frames: int = FRAMES):
    data = np.concatenate([body_columns(frames), *blocks], axis=1).astype(np.float32)
    torch.save({"data": torch.from_numpy(data), "objects": [f"{n}_base" for n in names],
                "metadata": {"scene": "s1", "expression": "move it"}, "joints": {}}, path)
    return path


@pytest.mark.parametrize("n", [1, 2, 3])
def test_dict_clip_of_n_objects_reads_the_handled_one(tmp_path, n):
    names = ["kettle", "desk", "sink"][:n]
    objects = write_objects(tmp_path / "objects", names)
    blocks = [object_block((0.5 + i, 0.1 * i, 0.8), 30.0 * (i + 1), 2.0 if i == 0 else 0.0) for i in range(n)]
    clip = write_dict_clip(tmp_path / f"s1_0_{','.join(names)}_111.pt", names, blocks)
    read = interact.load_interact_clip(clip)
    assert read.frames.shape == (FRAMES, 526 + 65 * n) and read.object == "kettle"
    assert interact.contact_flag(clip).all()  # the handled object's contact value, not another's
    seq = interact.read_clip(clip, objects)
    assert seq.template.name == "kettle" and len(seq) == FRAMES and seq.name == clip.stem
    # the box is centred on its origin, so its centroid is the block's position
    assert np.allclose(seq.object_translation, [0.5, 0.0, 0.8], atol=1e-6)
    assert np.allclose(seq.object_rotation[0], Rotation.from_euler("z", 30, degrees=True).as_matrix(), atol=1e-6)
    assert np.allclose(seq.joints[:, 0], body_columns()[:, 162:165], atol=1e-6)


def test_dict_clip_converts_to_a_bag(tmp_path):
    objects = write_objects(tmp_path / "objects", ["pan"])
    src = tmp_path / "src"
    src.mkdir()
    write_dict_clip(src / "s2_4_pan,gasstove_110.pt", ["pan", "gasstove"],
                    [object_block((0.4, 0.0, 0.9), 10.0, 1.0), object_block((1.0, 1.0, 0.0), 0.0, 0.0)])
    convert_interact([str(src), str(tmp_path / "bags"), "--objects", str(objects)])
    seq = bags.read_sequence_bag(tmp_path / "bags" / "s2_4_pan,gasstove_110")
    assert seq.template.name == "pan" and np.allclose(seq.object_translation, [0.4, 0.0, 0.9], atol=1e-5)


def test_dict_clips_that_do_not_add_up_are_refused(tmp_path, capsys):
    objects = write_objects(tmp_path / "objects", ["cup"])
    bad = write_dict_clip(tmp_path / "s3_0_cup,desk_110.pt", ["cup", "desk"], [object_block((0, 0, 1), 0, 0)])
    with pytest.raises(ClipFormatError, match=r"591 columns, expected 656 for the 2 object\(s\)"):
        interact.load_interact_clip(bad)
    with pytest.raises(SystemExit) as exc:
        convert_interact([str(bad), str(tmp_path / "out"), "--objects", str(objects)])
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert exc.value.code == 2 and len(err) == 1 and "s3_0_cup,desk_110.pt" in err[0]
    assert not (tmp_path / "out").exists()
    torch.save({"data": torch.zeros(5, 591)}, bad)
    with pytest.raises(ClipFormatError, match="without 'objects'"):
        interact.load_interact_clip(bad)
    torch.save({"data": torch.zeros(5, 591), "objects": []}, bad)
    with pytest.raises(ClipFormatError, match="non-empty list"):
        interact.load_interact_clip(bad)
    torch.save([1.0, 2.0], bad)
    with pytest.raises(ClipFormatError, match="holds a list"):
        interact.load_interact_clip(bad)
    nan = np.concatenate([body_columns(), object_block((0, 0, 1), 0, 0)], axis=1)
    nan[3, 530] = np.nan
    torch.save({"data": torch.from_numpy(nan), "objects": ["cup_base"]}, bad)
    with pytest.raises(ClipFormatError, match="NaN or inf \\(first at frame 3\\)"):
        interact.load_interact_clip(bad)
    write_dict_clip(bad, ["mug"], [object_block((0, 0, 1), 0, 0)])
    with pytest.raises(ClipFormatError, match="object 'mug'"):
        interact.read_clip(bad, objects)


def test_real_parahome_dict_clips(realdata, tmp_path):
    from tests.test_realdata import decodable_by_mcap, hand_object_distance

    src = realdata / "interact" / "ParaHome"
    names = ["s79_1_chair,desk,diningtable_100", "s110_16_cup,desk,diningtable_110"]
    convert_interact([str(src), str(tmp_path / "bags"), "--objects", str(realdata / "interact" / "objects"),
                      "--clips", *names])
    for name, obj in zip(names, ("chair", "cup")):
        seq = bags.read_sequence_bag(tmp_path / "bags" / name)
        raw = torch.load(src / f"{name}.pt", weights_only=True, map_location="cpu")
        data = raw["data"].detach().numpy()
        assert data.shape[1] == 526 + 65 * len(raw["objects"]) and seq.template.name == obj
        assert len(seq) == len(data) and np.allclose(seq.joints, data[:, 162:318].reshape(-1, 52, 3)[:, interact.JOINT_INDEX],
                                                     atol=1e-5)
        touched = data[:, 526 + 12] > 0.5
        near = hand_object_distance(seq)
        assert np.median(near[touched]) < 0.12 < np.median(near[~touched])  # hands at it while the clip says so
        assert decodable_by_mcap(tmp_path / "bags" / name) == 3 * len(seq) + 2
