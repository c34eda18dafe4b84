import numpy as np
import pytest
import trimesh

from coopdiff_core.body import JOINT, FreeBody
from coopdiff_core.contacts import extract_contacts, nearest, region_labels

pytestmark = pytest.mark.unit


def posed_rest(n=1):
    body = FreeBody()
    return body, *body.forward(np.broadcast_to(np.eye(3), (n, 22, 3, 3)), np.zeros((n, 3)))


def test_point_touching_a_hand_is_a_left_wrist_contact():
    body, joints, glob = posed_rest()
    # hand capsule of the left wrist runs along +x (rest frame) with radius 0.03
    hand = joints[0, JOINT["left_wrist"]] + np.array([0.05, 0.0, 0.0])
    pts = np.stack([hand + [0, 0.03 + 0.015, 0],   # 1.5 cm above the hand surface: contact
                    hand + [0, 0.03 + 0.025, 0],   # 2.5 cm: not
                    hand + [0, 0.01, 0],           # inside the hand: contact (penetration counts)
                    joints[0, 0] + [0, 0, 1.0]])   # 1 m in front of the pelvis: not
    regions = extract_contacts(body, joints, glob, pts[None])
    assert regions.tolist() == [[JOINT["left_wrist"], -1, JOINT["left_wrist"], -1]]


def test_box_on_the_back_touches_the_torso():
    body, joints, glob = posed_rest()
    spine = joints[0, JOINT["spine2"]]
    box = trimesh.creation.box(extents=(0.3, 0.4, 0.15)).subdivide().subdivide()
    # behind the back: the body faces +z in the rest frame; torso surface ~6 cm behind the spine
    verts = np.asarray(box.vertices) + spine + np.array([0.0, 0.0, -0.06 - 0.075 - 0.005])
    regions = extract_contacts(body, joints, glob, verts[None])
    touched = set(regions[regions >= 0].tolist())
    assert touched, "a box pressed to the back must touch"
    assert touched <= {JOINT[n] for n in ("spine1", "spine2", "spine3", "pelvis", "left_collar", "right_collar",
                                          "neck", "left_shoulder", "right_shoulder")}
    labels = region_labels(regions, 22)
    assert labels.shape == (1, 22) and labels[0, list(touched)].all() and labels.sum() == len(touched)


def test_far_object_has_no_contact_and_nearest():
    body, joints, glob = posed_rest(3)
    pts = np.full((3, 5, 3), 10.0)
    assert (extract_contacts(body, joints, glob, pts) == -1).all()
    assert nearest(joints[0, [5, 20]] + 1e-3, joints[0]).tolist() == [5, 20]


def test_culled_contacts_equal_the_brute_force_ones():
    """extract_contacts skips far capsules and far vertices; the result must not change."""
    from pathlib import Path

    from coopdiff_core.body import FreeBody
    from coopdiff_core.contacts import CONTACT_THRESHOLD_M
    from coopdiff_core.io.datasets import load_sequences

    body = FreeBody()
    bags = Path(__file__).resolve().parent.parent / "bags" / "synthetic" / "test"
    touching = 0
    for seq in load_sequences([bags], None, progress=False)[:3]:
        touch = (seq.contact_regions >= 0).any(1)
        frames = np.concatenate([np.nonzero(touch)[0][:60], np.nonzero(~touch)[0][:20]])
        joints, glob = body.forward(seq.local_rotations[frames], seq.joints[frames, 0])
        posed = seq.template.posed(seq.object_rotation[frames], seq.object_translation[frames])
        fast = extract_contacts(body, joints, glob, posed)
        sdf = body.signed_distance(joints, glob, posed)  # every vertex to every capsule
        brute = np.where(sdf < CONTACT_THRESHOLD_M, nearest(posed, joints), -1)
        np.testing.assert_array_equal(fast, brute)
        touching += (fast >= 0).sum()
    assert touching > 100  # the comparison covered real contacts
