"""The BEHAVE reader and converter on the real sample (skipped when it is absent)."""

import numpy as np
import pytest

from coopdiff_core.body import JOINT, FreeBody
from coopdiff_core.contacts import region_labels
from coopdiff_core.data import behave
from coopdiff_core.geometry import axis_angle_to_matrix
from coopdiff_core.io.bags import HUMAN_TOPIC, read_sequence_bag
from coopdiff_core.cli.convert_behave import main as convert_main

from .conftest import SAMPLE_NAME

pytestmark = pytest.mark.integration

TORSO = [JOINT[n] for n in ("pelvis", "spine1", "spine2", "spine3", "neck", "left_collar", "right_collar")]


@pytest.fixture(scope="module")
def converted(behave_sample, tmp_path_factory):
    out = tmp_path_factory.mktemp("bags")
    convert_main([str(behave_sample), str(out)])
    return out / SAMPLE_NAME


def plane_normal(points):
    centred = points - points.mean(0)
    return np.linalg.svd(centred, full_matrices=False)[2][-1]


def test_behave_vertical_is_minus_y(behave_sample):
    """BEHAVE's y axis points down: foot joints (posed in BEHAVE's own frame) lie on a plane normal to y."""
    with np.load(behave_sample / "sequences" / SAMPLE_NAME / "smpl_fit_all.npz") as d:
        poses, trans = d["poses"], d["trans"]
    local = axis_angle_to_matrix(poses[:, :66].reshape(-1, 22, 3))
    joints, _ = FreeBody().forward(local, trans + FreeBody().rest_joints()[0])
    feet = joints[:, [JOINT["left_foot"], JOINT["right_foot"]]].reshape(-1, 3)
    n = plane_normal(feet)
    angle = np.degrees(np.arccos(abs(n @ np.array([0.0, -1.0, 0.0]))))
    assert angle < 2.0
    # and the head is above the pelvis in the -y direction
    assert np.median(joints[:, JOINT["head"], 1] - joints[:, JOINT["pelvis"], 1]) < -0.3


def test_converted_sample(converted):
    seq = read_sequence_bag(converted)
    assert len(seq) == 1408
    np.testing.assert_allclose(np.diff(seq.stamps), 1 / 30, atol=1.01e-3)  # frame_times have ms resolution
    assert seq.fps == pytest.approx(30.0, abs=0.01)
    assert seq.stamps[0] == pytest.approx(3.0)
    assert seq.template.name == "backpack" and len(seq.template.vertices) == 548
    np.testing.assert_allclose(seq.template.vertices.mean(0), 0.0, atol=1e-9)  # centred template
    # z is up after conversion: the foot plane's normal is z, the head above the pelvis
    feet = seq.joints[:, [JOINT["left_foot"], JOINT["right_foot"]]].reshape(-1, 3)
    assert np.degrees(np.arccos(abs(plane_normal(feet)[2]))) < 2.0
    assert np.all(seq.joints[:, JOINT["head"], 2] > seq.joints[:, JOINT["pelvis"], 2])


def test_contacts_of_the_worn_backpack(converted):
    """The backpack is picked up, worn, held and set down: while it moves it is
    near the body, and most contacts fall on the torso."""
    seq = read_sequence_bag(converted)
    speed = np.linalg.norm(np.diff(seq.object_translation, axis=0), axis=1) * 30
    moving = np.flatnonzero(speed > 0.05) + 1
    assert len(moving) > 500
    body = FreeBody()
    joints, glob = body.forward(seq.local_rotations[moving], seq.pelvis[moving])
    gap = body.signed_distance(joints, glob, seq.object_vertices()[moving]).min(axis=1)
    assert np.median(gap) < 0.02
    assert np.percentile(gap, 90) < 0.08
    labels = region_labels(seq.contact_regions, 22)
    assert labels[moving].any(axis=1).mean() > 0.6
    counts = np.bincount(seq.contact_regions[seq.contact_regions >= 0].astype(int), minlength=22)
    assert counts[TORSO].sum() > 0.5 * counts.sum()
    # at the start the backpack rests on the floor (its lowest point at foot level)
    floor = np.median(seq.joints[:, [JOINT["left_foot"], JOINT["right_foot"]], 2])
    assert abs(seq.object_vertices()[0, :, 2].min() - floor) < 0.1


def test_the_worn_backpack_is_beyond_the_shipped_models_contacts(converted):
    """No training clip carries an object on the back: the fallback publishes constant velocity's object
    for most of the sample's histories (the spine touches the backpack), whatever the running scores, and
    leaves the body to the model."""
    from coopdiff_core.evaluate import history_of
    from coopdiff_core.predictor import Predictor
    from coopdiff_core.quality import Fallback

    seq = read_sequence_bag(converted)
    model = Predictor.from_checkpoint(None)
    fallback = Fallback("auto", support=model.support)
    chosen = [fallback.choose(model.history_window(history_of(seq, start, model.cfg))["contact_labels"])
              for start in range(0, len(seq) - model.cfg.past, 10)]
    assert np.mean([parts.object for parts, _ in chosen]) > 0.5 and not any(parts.body for parts, _ in chosen)
    assert JOINT["spine1"] in {j for _, regions in chosen for j in regions}
    assert JOINT["right_wrist"] not in {j for _, regions in chosen for j in regions}


def test_converter_refuses_existing_output(behave_sample, converted, capsys):
    with pytest.raises(SystemExit) as exc:
        convert_main([str(behave_sample), str(converted.parent)])
    assert exc.value.code == 2
    assert "already exists" in capsys.readouterr().err
    assert (converted / "metadata.yaml").is_file()  # the old bag is untouched


def test_human_topic_count(converted):
    from rosbags.rosbag2 import Reader

    with Reader(converted) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[HUMAN_TOPIC] == counts["/hoi/object/pose"] == counts["/hoi/contacts"] == 1408
    assert counts["/hoi/object/mesh"] == counts["/hoi/object/id"] == 1


def test_overwrite_replaces(small_behave, tmp_path):
    out = tmp_path / "out"
    convert_main([str(small_behave), str(out)])
    convert_main([str(small_behave), str(out), "--overwrite"])
    assert len(read_sequence_bag(out / SAMPLE_NAME)) == 60
    assert sorted(p.name for p in out.iterdir()) == [SAMPLE_NAME]  # no temporary leftovers


def test_smplh_dir_path(small_behave, tmp_path):
    from .test_body import make_standin_smplh

    (tmp_path / "smplh" / "neutral").mkdir(parents=True)
    make_standin_smplh(tmp_path / "smplh" / "neutral" / "model.npz")
    out = tmp_path / "out"
    convert_main([str(small_behave), str(out), "--smplh-dir", str(tmp_path / "smplh")])
    seq = read_sequence_bag(out / SAMPLE_NAME)
    assert seq.body_model == "smplh" and len(seq) == 60


def test_object_category_and_split():
    from pathlib import Path

    assert behave.object_category(Path("Date03_Sub04_chairblack_hand")) == "chairblack"
    assert behave.is_test_sequence("Date03_Sub04_chairblack_hand")
    assert not behave.is_test_sequence(SAMPLE_NAME)
