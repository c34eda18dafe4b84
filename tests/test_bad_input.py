"""Bad BEHAVE input: one clear error naming the file, and nothing half-written."""

import numpy as np
import pytest

from coopdiff_core.cli.convert_behave import main as convert_main

from .conftest import SAMPLE_NAME

pytestmark = pytest.mark.integration


def rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    np.savez(path, **arrays)


def run_convert(root, out, capsys):
    with pytest.raises(SystemExit) as exc:
        convert_main([str(root), str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert not out.exists(), "nothing may be left behind, not even an empty folder"
    return err


def human_file(root):
    return root / "sequences" / SAMPLE_NAME / "smpl_fit_all.npz"


def object_file(root):
    return root / "sequences" / SAMPLE_NAME / "object_fit_all.npz"


def test_missing_key(small_behave, tmp_path, capsys):
    rewrite(human_file(small_behave), trans=None)
    err = run_convert(small_behave, tmp_path / "out", capsys)
    assert "smpl_fit_all.npz" in err and "missing keys ['trans']" in err


def test_mismatched_frame_counts(small_behave, tmp_path, capsys):
    with np.load(object_file(small_behave)) as d:
        rewrite(object_file(small_behave), angles=d["angles"][:-3])
    err = run_convert(small_behave, tmp_path / "out", capsys)
    assert "object_fit_all.npz" in err and "'angles'" in err and "60 frames" in err


def test_nan(small_behave, tmp_path, capsys):
    with np.load(human_file(small_behave)) as d:
        poses = d["poses"].copy()
    poses[17, 5] = np.nan
    rewrite(human_file(small_behave), poses=poses)
    err = run_convert(small_behave, tmp_path / "out", capsys)
    assert "smpl_fit_all.npz" in err and "NaN" in err and "frame 17" in err


def test_truncated_npz(small_behave, tmp_path, capsys):
    path = object_file(small_behave)
    path.write_bytes(path.read_bytes()[:200])
    err = run_convert(small_behave, tmp_path / "out", capsys)
    assert "object_fit_all.npz" in err and "truncated" in err


def test_unknown_object(small_behave, tmp_path, capsys):
    renamed = small_behave / "sequences" / "Date01_Sub01_teapot_hand"
    (small_behave / "sequences" / SAMPLE_NAME).rename(renamed)
    err = run_convert(small_behave, tmp_path / "out", capsys)
    assert "unknown object 'teapot'" in err


def test_unknown_sequence(small_behave, tmp_path, capsys):
    with pytest.raises(SystemExit):
        convert_main([str(small_behave), str(tmp_path / "out"), "--sequences", "Date09_nope"])
    assert "no such sequences" in capsys.readouterr().err


def test_unwritable_output(small_behave, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(SystemExit) as exc:
        convert_main([str(small_behave), str(blocker / "out")])
    assert exc.value.code == 2
    assert "cannot create output directory" in capsys.readouterr().err


def test_failed_write_leaves_nothing(small_behave, tmp_path, monkeypatch):
    """A crash in the middle of writing a bag leaves neither the bag nor a temporary folder."""
    from coopdiff_core.data.behave import read_sequence
    from coopdiff_core.io import bags

    seq = read_sequence(small_behave, SAMPLE_NAME)
    calls = {"n": 0}
    real = bags.conv.human_pose_msg

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 30:
            raise OSError("disk full")
        return real(*args, **kwargs)

    monkeypatch.setattr(bags.conv, "human_pose_msg", failing)
    with pytest.raises(OSError, match="disk full"):
        bags.write_sequence_bag(seq, tmp_path / "out" / "bag")
    assert list((tmp_path / "out").iterdir()) == []


@pytest.mark.parametrize("change, message", [
    (dict(frame_times=np.array([], dtype="<U9")), "0 frames"),
    (dict(betas=np.zeros((0,), np.float32)), "'betas' is empty"),
    ("poses_1d", "'poses' has shape"),
    ("trans_1d", "'trans' has shape"),
])
def test_malformed_arrays_give_one_line(small_behave, tmp_path, capsys, change, message):
    path = human_file(small_behave)
    with np.load(path, allow_pickle=False) as data:
        t = len(data["frame_times"])
    if change == "poses_1d":
        change = dict(poses=np.zeros(t, np.float32))
    elif change == "trans_1d":
        change = dict(trans=np.zeros(t, np.float32))
    rewrite(path, **change)
    err = run_convert(small_behave, tmp_path / "out", capsys)
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and message in lines[0] and "smpl_fit_all.npz" in lines[0], err
    assert "Traceback" not in err
