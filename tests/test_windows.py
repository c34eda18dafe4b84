import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from coopdiff_core.body import JOINT
from coopdiff_core.data.splits import is_test_sequence
from coopdiff_core.data.windows import (WindowConfig, WindowDataset, WindowError, make_window,
                                        window_starts)
from coopdiff_core.geometry import sixd_to_matrix

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit


def test_window_shapes_and_canonical_frame():
    seq = handmade_sequence(40)
    cfg = WindowConfig(points_per_region=2)
    w = make_window(seq, 3, cfg)
    assert w["joints"].shape == (35, 22, 3) and w["rot6d"].shape == (35, 22, 6)
    assert w["obj_trans"].shape == (35, 3) and w["obj_rot6d"].shape == (35, 6)
    assert w["contact_points"].shape == (35, 22, 2, 3) and w["contact_anchors"].shape == (22, 2, 3)
    assert w["contact_mask"].shape == (22,) and w["contact_labels"].shape == (35, 22)
    np.testing.assert_allclose(w["joints"][0, JOINT["pelvis"]], 0.0, atol=1e-6)
    across = w["joints"][0, JOINT["left_hip"]] - w["joints"][0, JOINT["right_hip"]]
    assert across[0] == pytest.approx(0.0, abs=1e-6) and across[1] > 0  # facing +x, left is +y
    # canonical -> world recovers the sequence
    world = w["joints"] @ w["canon_rot"] + w["canon_origin"]
    np.testing.assert_allclose(world, seq.joints[3:38], atol=1e-5)


def test_contact_anchors_follow_the_object():
    seq = handmade_sequence(70)  # the box reaches the right hand at frame 27
    w = make_window(seq, 20, WindowConfig())
    # the anchors come from the history only: the regions touched in its 10 frames
    np.testing.assert_array_equal(w["contact_mask"], w["contact_labels"][:10].any(0))
    assert w["contact_mask"][JOINT["right_wrist"]], "the box reaches the right hand in this history"
    assert w["contact_mask"].sum() <= w["contact_labels"].any(0).sum()
    rot = sixd_to_matrix(w["obj_rot6d"].astype(np.float64))
    expected = np.einsum("tab,jsb->tjsa", rot, w["contact_anchors"]) + w["obj_trans"][:, None, None]
    np.testing.assert_allclose(w["contact_points"], expected, atol=1e-5)
    # the anchor is a template vertex that touched the region
    j = JOINT["right_wrist"]
    assert np.min(np.linalg.norm(seq.template.vertices - w["contact_anchors"][j, 0], axis=1)) < 1e-6
    # empty regions carry zeros
    assert np.all(w["contact_anchors"][~w["contact_mask"]] == 0)
    # the same window gives the same subset every time
    again = make_window(seq, 20, WindowConfig())
    np.testing.assert_array_equal(again["contact_anchors"], w["contact_anchors"])
    # a history before the contact: no anchor, though the future touches
    early = make_window(seq, 0, WindowConfig())
    assert not early["contact_mask"][j] and early["contact_labels"][:, j].any()


def test_a_checkpoint_window_config_with_the_retired_anchor_option():
    assert WindowConfig.from_dict({"past": 10, "anchor_frames": "past"}) == WindowConfig()
    with pytest.raises(ValueError, match="anchor_frames, an option tried and not adopted"):
        WindowConfig.from_dict({"anchor_frames": "window"})


def test_strides_and_dataset():
    seq = handmade_sequence(80)
    cfg = WindowConfig()
    assert window_starts(seq, cfg, test=False).tolist() == list(range(46))
    assert window_starts(seq, cfg, test=True).tolist() == [0, 35]  # non-overlapping
    ds = WindowDataset([seq], cfg)
    batch = next(iter(DataLoader(ds, batch_size=4)))
    assert batch["joints"].shape == (4, 35, 22, 3) and batch["joints"].dtype == torch.float32
    assert ds.describe(2) == ("handmade", 2)


def test_short_sequence_and_rate_errors():
    with pytest.raises(WindowError, match="shorter than one window"):
        window_starts(handmade_sequence(20), WindowConfig(), test=False)
    with pytest.raises(WindowError, match="not a whole multiple"):
        window_starts(handmade_sequence(80), WindowConfig(fps=20.0), test=False)
    assert len(window_starts(handmade_sequence(80), WindowConfig(fps=15.0, past=5, future=10), False)) > 0
    with pytest.raises(WindowError, match="no sequences"):
        WindowDataset([])


def test_splits():
    assert is_test_sequence("Date03_Sub05_boxlarge_hand")
    assert not is_test_sequence("Date01_Sub01_backpack_back")
    assert is_test_sequence("synth_s1_0003_box_carry") and not is_test_sequence("synth_s0_0003_box_carry")
    assert is_test_sequence("synth_s7_0000_box_lift", synthetic_test_seeds=(7,))


def test_sequence_slice_for_a_within_sequence_split():
    seq = handmade_sequence(80)
    head, tail = seq.slice(0, 56), seq.slice(56, 80)
    assert len(head) == 56 and len(tail) == 24 and head.name == seq.name
    np.testing.assert_array_equal(tail.joints, seq.joints[56:])
    np.testing.assert_array_equal(tail.contact_regions, seq.contact_regions[56:])
    with pytest.raises(WindowError, match="shorter than one window"):
        window_starts(tail, WindowConfig(), test=True)
