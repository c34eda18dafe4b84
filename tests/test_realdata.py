"""Real captures: joint rotations fitted to positions, and the InterAct / SkillMimic converters on
the real files in ../shared/realdata (skipped when it is absent)."""

import numpy as np
import pytest
import torch
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from coopdiff_core.body import FREE_REST_JOINTS, JOINT, forward_kinematics
from coopdiff_core.data import interact, skillmimic
from coopdiff_core.skeleton_fit import bone_direction_error_deg, fit_rotations
from coopdiff_core.io import bags
from coopdiff_core.cli.convert_interact import main as convert_interact
from coopdiff_core.cli.convert_skillmimic import main as convert_skillmimic

pytestmark = pytest.mark.integration


def test_fitted_rotations_reproduce_positions_of_the_rest_skeleton():
    rng = np.random.default_rng(0)
    local = Rotation.from_rotvec(rng.normal(scale=0.5, size=(50 * 22, 3))).as_matrix().reshape(50, 22, 3, 3)
    joints, _ = forward_kinematics(local, rng.normal(size=(50, 3)), FREE_REST_JOINTS)
    fitted = fit_rotations(joints)
    again, _ = forward_kinematics(fitted, joints[:, 0], FREE_REST_JOINTS)
    assert np.abs(again - joints).max() < 1e-9
    assert bone_direction_error_deg(joints, fitted).max() < 1e-4


def test_fit_refuses_bad_positions():
    with pytest.raises(ValueError, match="must be"):
        fit_rotations(np.zeros((3, 21, 3)))
    bad = np.zeros((3, 22, 3))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_rotations(bad)


def hand_object_distance(seq):
    hands = seq.joints[:, [JOINT["left_wrist"], JOINT["right_wrist"]]]
    verts = seq.object_vertices()
    return np.linalg.norm(verts[:, None] - hands[:, :, None], axis=-1).min(axis=(1, 2))


def decodable_by_mcap(bag):
    with open(next(bag.glob("*.mcap")), "rb") as f:
        return sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())


def test_interact_clips(realdata, tmp_path):
    src = realdata / "interact" / "OMOMO"
    names = ["sub2_largetable_000", "sub2_woodchair_007"]
    convert_interact([str(src), str(tmp_path / "bags"), "--clips", *names])
    for name in names:
        seq = bags.read_sequence_bag(tmp_path / "bags" / name)
        raw = torch.load(src / f"{name}.pt", weights_only=True, map_location="cpu").detach().numpy()
        assert len(seq) == len(raw) and abs(seq.fps - 30.0) < 1e-6
        assert np.allclose(seq.joints, raw[:, 162:318].reshape(-1, 52, 3)[:, interact.JOINT_INDEX], atol=1e-5)
        assert np.all(np.isfinite(seq.joints))
        flag = raw[:, 330] > 0.5
        near = hand_object_distance(seq)
        assert np.median(near[flag]) < 0.12 < np.median(near[~flag])  # hands at the object while the clip says so
        ours = (seq.contact_regions >= 0).any(1)
        assert (ours == flag).mean() > 0.7
        assert decodable_by_mcap(tmp_path / "bags" / name) == 3 * len(seq) + 2
        # single-child bones follow the data exactly; the pelvis and spine3 fits differ from the data by
        # a constant shape difference of the free skeleton, not by a pose error that changes over time
        err = bone_direction_error_deg(seq.joints, seq.local_rotations)
        assert np.median(err) < 1e-3 and err.std(axis=0).max() < 2.0


def test_interact_object_without_a_mesh_is_its_points_hull(realdata, tmp_path, capsys):
    clip = tmp_path / "src" / "SOME" / "sub9_monitor_001.pt"  # another subject and object, same format
    clip.parent.mkdir(parents=True)
    raw = torch.load(realdata / "interact" / "OMOMO" / "sub2_largetable_000.pt", weights_only=True,
                     map_location="cpu").detach()[:40]
    torch.save(raw.clone(), clip)
    convert_interact([str(clip), str(tmp_path / "bags"), "--objects", str(realdata / "interact" / "objects")])
    assert "convex hull" in capsys.readouterr().out
    seq = bags.read_sequence_bag(tmp_path / "bags" / "sub9_monitor_001")
    assert seq.template.name == "monitor" and len(seq) == 40


def test_skillmimic_clips(realdata, tmp_path):
    ball = realdata / "skillmimic" / "BallPlay-M" / "back" / "041_018pickle_pick2back_7.pt"
    home = realdata / "skillmimic" / "ParaHome" / "place_kettle" / "003_s10_place_kettle_2580_2680.pt"
    convert_skillmimic([str(ball), str(home), str(tmp_path / "bags"), "--objects",
                        str(realdata / "skillmimic" / "objects")])
    seq = bags.read_sequence_bag(tmp_path / "bags" / ball.stem)
    raw = torch.load(ball, weights_only=True, map_location="cpu").detach().numpy()
    assert len(seq) == (len(raw) + 1) // 2 and abs(seq.fps - 30.0) < 1e-6  # 60 -> 30 fps
    assert seq.template.name == "ball"
    flag = raw[::2, 336] > 0.5
    assert np.median(hand_object_distance(seq)[flag]) < 0.15
    kettle = bags.read_sequence_bag(tmp_path / "bags" / home.stem)
    assert kettle.template.name == "kettle" and np.all(np.isfinite(kettle.joints))
    assert (kettle.contact_regions >= 0).any(1).mean() > 0.3
    assert decodable_by_mcap(tmp_path / "bags" / ball.stem) == 3 * len(seq) + 2


def test_parahome_two_objects_take_the_moving_one(realdata):
    clip = realdata / "skillmimic" / "ParaHome" / "pour_kettlecup" / "010_s6_pour_kettlecup_1650_1860.pt"
    seq = skillmimic.read_parahome(clip, realdata / "skillmimic" / "objects")
    assert seq.template.name == "kettle"


def test_converters_fail_cleanly(realdata, tmp_path, capsys):
    bad = tmp_path / "src" / "OMOMO" / "sub2_largetable_999.pt"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"not a tensor")
    with pytest.raises(SystemExit) as exc:
        convert_interact([str(bad.parent.parent), str(tmp_path / "out"), "--objects",
                          str(realdata / "interact" / "objects")])
    assert exc.value.code == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(err) == 1 and "sub2_largetable_999.pt" in err[0] and "not a readable tensor" in err[0]
    assert err[0].endswith(")")  # the whole message on one line
    assert not (tmp_path / "out").exists()  # nothing made before the input was read
    torch.save(torch.zeros(10, 100), bad)
    with pytest.raises(SystemExit):
        convert_interact([str(bad), str(tmp_path / "out"), "--objects", str(realdata / "interact" / "objects")])
    assert "expected (frames, 591)" in capsys.readouterr().err
    cup = realdata / "skillmimic" / "ParaHome" / "drink_cup"
    with pytest.raises(SystemExit):
        convert_skillmimic([str(cup), str(tmp_path / "out2"), "--objects", str(realdata / "skillmimic" / "objects")])
    assert "no mesh for its object 'cup'" in capsys.readouterr().err


def test_converters_never_overwrite(realdata, tmp_path, capsys):
    home = realdata / "skillmimic" / "ParaHome" / "place_pan"
    convert_skillmimic([str(home), str(tmp_path / "bags"), "--objects", str(realdata / "skillmimic" / "objects")])
    with pytest.raises(SystemExit) as exc:
        convert_skillmimic([str(home), str(tmp_path / "bags"), "--objects", str(realdata / "skillmimic" / "objects")])
    assert exc.value.code == 2 and "already exists" in capsys.readouterr().err
    convert_skillmimic([str(home), str(tmp_path / "bags"), "--objects", str(realdata / "skillmimic" / "objects"),
                        "--overwrite"])


def test_split_lists_each_clip_once_and_excludes_repeats():
    import json

    from coopdiff_core.data.splits import REAL_SPLIT_FILE, split_of

    table = json.loads(REAL_SPLIT_FILE.read_text())["splits"]
    names = [c for dataset in table.values() for clips in dataset.values() for c in clips]
    assert len(names) == len(set(names))
    assert split_of("023pickle_layup_7") == "excluded" and split_of("034_023pickle_layup_007_019") == "train"
    assert split_of("010_s6_pour_kettlecup_1650_1860") == "excluded"


def test_the_split_holds_out_whole_people_scenes_and_objects():
    """No val or test subject, scene or object of a dataset is among its training clips (the rule written in
    real_split.json), and the lists are what the rule gives."""
    import json

    from coopdiff_core.data.splits import REAL_SPLIT_FILE, clip_group, make_real_split

    table = json.loads(REAL_SPLIT_FILE.read_text())
    splits = table["splits"]
    objects = {"OMOMO": lambda c: c.split("_")[1], "ParaHome-InterAct": lambda c: c.split("_")[2].split(",")[0]}
    for dataset, held in table["held_out"].items():
        train = splits[dataset]["train"]
        train_groups = {clip_group(dataset, c) for c in train}
        train_objects = {objects[dataset](c) for c in train}
        for side in ("val", "test"):
            clips = splits[dataset][side]
            assert clips and {clip_group(dataset, c) for c in clips} == set(held[side])
            assert not {clip_group(dataset, c) for c in clips} & train_groups
            new = [c for c in clips if objects[dataset](c) not in train_objects]
            assert len(new) >= len(clips) - 1, (dataset, side)  # at most one clip of a known object (sub1's table)
        assert not set(held["val"]) & set(held["test"])
    clips = {d: [c for s in v.values() for c in s] for d, v in splits.items()}
    indomain = {d: v.get("test_indomain", []) for d, v in splits.items()}
    excluded = {d: v.get("excluded", []) for d, v in splits.items()}
    assert make_real_split(clips, table["held_out"], indomain, excluded) == splits
    assert "BEHAVE" in table["left_out_datasets"] and "BEHAVE" not in splits


def test_no_frame_of_one_side_reappears_on_another(realdata):
    """Clips of the real split share no body frame across train, val and test (a repeated clip would)."""
    from coopdiff_core.data.splits import split_of

    layouts = [("interact/OMOMO/*.pt", slice(162, 318)), ("skillmimic/BallPlay-M/*/*.pt", slice(165, 324)),
               ("skillmimic/ParaHome/*/*.pt", slice(189, 402)), ("interact/ParaHome/*.pt", slice(162, 318))]
    for pattern, cols in layouts:
        seen: dict[bytes, str] = {}
        for clip in sorted(realdata.glob(pattern)):
            side = split_of(clip.stem)
            if side == "excluded":
                continue
            frames = interact.load_interact_clip(clip).frames[:, cols].round(5) if "interact" in pattern else \
                torch.load(clip, weights_only=True, map_location="cpu").detach().numpy()[:, cols].round(5)
            for row in frames:
                other = seen.setdefault(row.tobytes(), side)
                assert other == side, f"{clip.stem} ({side}) repeats a frame of a {other} clip"
