import numpy as np
import pytest

from coopdiff_core.body import FREE_REST_JOINTS, JOINT, PARENTS
from coopdiff_core.data.synthetic import ACTIONS, SHAPES, generate_sequence, generate_sequences

pytestmark = pytest.mark.integration

# Every shape and every action at least once, in mixed pairs.
CASES = [("box", "lift"), ("chair", "carry"), ("cylinder", "push"), ("backpack", "pull"), ("box", "turn"),
         ("cylinder", "carry"), ("backpack", "lift"), ("chair", "turn"), ("box", "push"), ("chair", "pull")]
WRISTS = (JOINT["left_wrist"], JOINT["right_wrist"])
FEET = [JOINT[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]


@pytest.fixture(scope="module")
def sequences():
    return [generate_sequence(5, i, shape=shape, action=action) for i, (shape, action) in enumerate(CASES)]


def object_moves(seq) -> np.ndarray:
    """(T-1,) True where the object pose differs from the previous frame."""
    rot = np.abs(np.diff(seq.object_rotation, axis=0)).max(axis=(1, 2))
    pos = np.abs(np.diff(seq.object_translation, axis=0)).max(axis=1)
    return (rot > 1e-9) | (pos > 1e-9)


def test_cases_cover_every_shape_and_action():
    assert {s for s, _ in CASES} == set(SHAPES) and {a for _, a in CASES} == set(ACTIONS)


def test_same_seed_and_index_reproduce_exactly():
    a, b = generate_sequence(3, 7), generate_sequence(3, 7)
    assert a.name == b.name
    for key in ("stamps", "local_rotations", "pelvis", "joints", "object_rotation", "object_translation",
                "contact_regions"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    np.testing.assert_array_equal(a.template.vertices, b.template.vertices)
    other = generate_sequence(4, 7)  # another seed: another motion, whatever the names say
    assert not np.array_equal(other.pelvis, a.pelvis) and not np.array_equal(other.joints, a.joints)


def test_generate_sequences_names_by_seed_and_index():
    seqs = generate_sequences(2, seed=9)
    for i, seq in enumerate(seqs):
        shape, action = seq.name.split("_")[3:]
        assert seq.name == f"synth_s9_{i:04d}_{shape}_{action}"
        assert shape in SHAPES and action in ACTIONS and seq.template.name == f"synth_{shape}"
    assert generate_sequence(9, 0, name="mine").name == "mine"


def test_unknown_shape_or_action_is_rejected():
    with pytest.raises(ValueError, match="shape"):
        generate_sequence(0, 0, shape="sofa")
    with pytest.raises(ValueError, match="action"):
        generate_sequence(0, 0, action="throw")


def test_sequences_are_valid_30fps_and_about_6_to_12_s(sequences):
    for seq in sequences:
        seq.validate()
        np.testing.assert_allclose(np.diff(seq.stamps), 1 / 30, atol=1e-9)
        assert 0.0 <= seq.stamps[0] < 1.0
        assert 5.0 < len(seq) / 30 < 15.0, seq.name


def test_templates_are_centred_and_finely_sampled(sequences):
    for seq in sequences:
        verts = seq.template.vertices
        np.testing.assert_allclose(verts.mean(axis=0), 0.0, atol=1e-9)
        assert 250 <= len(verts) <= 2000, (seq.name, len(verts))


def test_object_is_still_unless_touched_and_moves_only_with_hands(sequences):
    for seq in sequences:
        moves = object_moves(seq)
        touched = (seq.contact_regions >= 0).any(axis=1)
        untouched = ~touched[1:] & ~touched[:-1]
        assert not np.any(moves & untouched), seq.name
        assert moves.sum() > 20, seq.name  # every action moves the object
        during = seq.contact_regions[1:][moves]
        # a hand is on it on every frame it moves
        assert np.all(np.isin(during, WRISTS).any(axis=1)), seq.name


def test_object_starts_and_ends_on_the_floor(sequences):
    for seq in sequences:
        z = seq.object_vertices()[..., 2].min(axis=1)
        assert abs(z[0]) < 0.01 and abs(z[-1]) < 0.01, seq.name
        assert z.min() > -0.01, seq.name


def test_walker_stops_before_grasping_and_object_waits(sequences):
    for seq in sequences:
        first_move = int(np.argmax(object_moves(seq)))
        first_touch = int(np.argmax((seq.contact_regions >= 0).any(axis=1)))
        assert first_touch <= first_move
        # the walker approached from afar and stood still when the hands arrived
        assert np.linalg.norm(seq.pelvis[0, :2] - seq.pelvis[first_touch, :2]) > 0.5
        speed = np.linalg.norm(np.diff(seq.pelvis[:, :2], axis=0), axis=1) * 30
        assert speed[first_touch - 1] < 0.05, seq.name


def test_feet_stay_on_the_floor_and_bones_keep_their_length(sequences):
    rest = np.linalg.norm(FREE_REST_JOINTS[1:] - FREE_REST_JOINTS[list(PARENTS[1:])], axis=1)
    for seq in sequences:
        lowest = seq.joints[:, FEET, 2].min(axis=1)
        assert np.mean((lowest > -0.03) & (lowest < 0.15)) > 0.95, seq.name
        bones = np.linalg.norm(seq.joints[:, 1:] - seq.joints[:, list(PARENTS[1:])], axis=2)
        np.testing.assert_allclose(bones, np.broadcast_to(rest, bones.shape), atol=1e-9)


def test_rest_pose_faces_world_x_standing_upright(sequences):
    seq = sequences[0]
    # the head is above the pelvis and the left hip lies to the left (+y) of the heading
    up = seq.joints[:, JOINT["head"]] - seq.pelvis
    assert np.all(up[:, 2] > 0.3)
    heading = np.diff(seq.pelvis[:, :2], axis=0)
    walking = np.linalg.norm(heading, axis=1) * 30 > 0.5
    across = (seq.joints[:, JOINT["left_hip"]] - seq.joints[:, JOINT["right_hip"]])[1:][walking, :2]
    cross_z = heading[walking, 0] * across[:, 1] - heading[walking, 1] * across[:, 0]
    assert np.mean(cross_z > 0) > 0.9  # left hip is on the left of forward motion
