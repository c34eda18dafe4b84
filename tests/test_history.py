import numpy as np
import pytest

from coopdiff_core.history import HistoryBuffer

from .test_bags import handmade_sequence

pytestmark = pytest.mark.unit

SEQ = handmade_sequence(60)


def feed(buf, i, stamp=None, human=True, obj=True):
    stamp = SEQ.stamps[i] if stamp is None else stamp
    added = False
    if human:
        added |= buf.add_human(stamp, SEQ.joints[i], SEQ.local_rotations[i])
    if obj:
        added |= buf.add_object(stamp, SEQ.object_rotation[i], SEQ.object_translation[i])
    return added


def make():
    buf = HistoryBuffer(past=10, fps=30.0)
    buf.set_template(SEQ.template)
    return buf


def test_pairs_and_slides():
    buf = make()
    for i in range(9):
        assert feed(buf, i)
    assert not buf.ready() and buf.fill == pytest.approx(0.9)
    feed(buf, 9)
    assert buf.ready()
    for i in range(10, 15):
        feed(buf, i)
    h = buf.history()
    np.testing.assert_allclose(h.stamps, SEQ.stamps[5:15])
    np.testing.assert_allclose(h.joints, SEQ.joints[5:15])
    np.testing.assert_array_equal(h.contact_regions, SEQ.contact_regions[5:15])  # same contacts as the converter


def test_human_without_object_waits():
    buf = make()
    for i in range(12):
        feed(buf, i, obj=False)
    assert len(buf.frames) == 0 and not buf.ready()


def test_frames_before_the_mesh_are_kept():
    buf = HistoryBuffer(past=10, fps=30.0)
    for i in range(10):
        feed(buf, i)
    assert not buf.ready()  # no object shape yet
    buf.set_template(SEQ.template)
    assert buf.ready()
    np.testing.assert_array_equal(buf.history().contact_regions, SEQ.contact_regions[:10])


def test_pairing_tolerance():
    buf = make()
    buf.add_human(1.0, SEQ.joints[0], SEQ.local_rotations[0])
    assert not buf.add_object(1.02, SEQ.object_rotation[0], SEQ.object_translation[0])  # 20 ms apart
    assert buf.add_human(1.025, SEQ.joints[1], SEQ.local_rotations[1])  # 5 ms from the object: paired


def test_decimates_fast_input_and_fills_slow_input():
    buf = make()
    for k, t in enumerate(np.arange(0, 0.5, 1 / 60)):  # 60 Hz input
        i = k // 2
        buf.add_human(t, SEQ.joints[i], SEQ.local_rotations[i])
        buf.add_object(t, SEQ.object_rotation[i], SEQ.object_translation[i])
    stamps = np.array([f.stamp for f in buf.frames])
    np.testing.assert_allclose(np.diff(stamps), 1 / 30, atol=1e-9)
    buf = make()
    for k, t in enumerate(np.arange(0, 0.6, 1 / 15)):  # 15 Hz input: every other frame interpolated
        feed(buf, k, stamp=t)
    stamps = np.array([f.stamp for f in buf.frames])
    np.testing.assert_allclose(np.diff(stamps), 1 / 30, atol=1e-9)
    mid = buf.frames[1]
    np.testing.assert_allclose(mid.joints, 0.5 * (SEQ.joints[0] + SEQ.joints[1]), atol=1e-12)
    assert mid.contact_regions is not None


def test_resets():
    buf = make()
    for i in range(12):
        feed(buf, i)
    feed(buf, 40, stamp=SEQ.stamps[11] + 0.5)  # gap
    assert len(buf.frames) == 1 and "gap" in buf.last_reset_reason
    feed(buf, 41, stamp=SEQ.stamps[11] + 0.5 - 0.3)  # time goes back
    assert len(buf.frames) == 1 and buf.last_reset_reason == "time went back"
    for i in range(3):
        feed(buf, i, stamp=10 + i / 30)
    other = handmade_sequence(5).template
    other.name = "another_box"
    buf.set_template(other)
    assert len(buf.frames) == 0 and buf.last_reset_reason == "new object"
    resets = buf.resets
    buf.set_template(other)  # the same object again: nothing happens
    assert buf.resets == resets
