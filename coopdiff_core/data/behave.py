"""Read BEHAVE sequences (behave-30fps-params-v1 layout) into `Sequence`s.

BEHAVE's world is camera based with y pointing DOWN; bags use REP-103. The
fixed rotation BEHAVE_TO_REP103 maps BEHAVE (x right, y down, z away from the
camera) to (x forward = away from the camera, y left, z up).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from coopdiff_core.body import NUM_JOINTS, BodyModel, FreeBody
from coopdiff_core.geometry import axis_angle_to_matrix
from coopdiff_core.objects import load_template
from coopdiff_core.sequence import Sequence, build_sequence

BEHAVE_TO_REP103 = np.array([[0.0, 0.0, 1.0],
                             [-1.0, 0.0, 0.0],
                             [0.0, -1.0, 0.0]])

HUMAN_FILE, OBJECT_FILE = "smpl_fit_all.npz", "object_fit_all.npz"
HUMAN_KEYS = ("poses", "betas", "trans", "frame_times")
OBJECT_KEYS = ("angles", "trans", "frame_times")


class BehaveFormatError(ValueError):
    """A BEHAVE file is missing, unreadable or inconsistent; the message names it."""


def list_sequences(root: str | Path) -> list[Path]:
    """Sequence folders under `<root>/sequences` that hold both fit files."""
    seq_root = Path(root) / "sequences"
    if not seq_root.is_dir():
        raise BehaveFormatError(f"{root}: no 'sequences' folder (expected BEHAVE_ROOT/sequences/<name>/)")
    return sorted(p for p in seq_root.iterdir() if (p / HUMAN_FILE).is_file() or (p / OBJECT_FILE).is_file())


def is_test_sequence(name: str) -> bool:
    """The InterDiff/CoopDiff split: sequences recorded on Date03 are the test set."""
    return name.startswith("Date03")


def _load_npz(path: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise BehaveFormatError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in keys if k not in data.files]
            if missing:
                raise BehaveFormatError(f"{path}: missing keys {missing} (has {sorted(data.files)})")
            return {k: np.asarray(data[k]) for k in keys}
    except BehaveFormatError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise BehaveFormatError(f"{path}: unreadable or truncated npz ({exc})") from exc


def _check_finite(path: Path, arrays: dict[str, np.ndarray], keys: tuple[str, ...]) -> None:
    for k in keys:
        bad = ~np.isfinite(arrays[k].astype(np.float64))
        if bad.any():
            frame = int(np.argwhere(bad)[0][0])
            raise BehaveFormatError(f"{path}: '{k}' contains NaN or inf (first at frame {frame})")


def parse_frame_times(path: Path, times: np.ndarray) -> np.ndarray:
    """'t0003.000' -> 3.0 seconds.

    Args:
        path: the file the times come from, for the error message.
        times: (T,) BEHAVE frame times, strings of the form 't0003.000'.

    Returns:
        (T,) float64 stamps, seconds.

    Raises:
        BehaveFormatError: a time not of that form.
    """
    try:
        return np.array([float(str(t).lstrip("t")) for t in times], dtype=np.float64)
    except ValueError as exc:
        raise BehaveFormatError(f"{path}: frame_times are not of the form 't0003.000' ({exc})") from exc


def object_category(seq_dir: Path) -> str:
    """From info.json's 'cat', else the third field of DateXX_SubYY_<object>_<action>."""
    info = seq_dir / "info.json"
    if info.is_file():
        try:
            cat = json.loads(info.read_text()).get("cat")
        except json.JSONDecodeError as exc:
            raise BehaveFormatError(f"{info}: not valid JSON ({exc})") from exc
        if cat:
            return str(cat)
    parts = seq_dir.name.split("_")
    if len(parts) < 3:
        raise BehaveFormatError(f"{seq_dir}: cannot tell the object: no info.json and the name is not "
                                "DateXX_SubYY_<object>_<action>")
    return parts[2]


def find_template(root: Path, category: str) -> Path:
    """`objects/<cat>/<cat>.obj` (full resolution), else `objects/<cat>/*_f1000.ply`.

    Args:
        root: the BEHAVE root folder.
        category: the object's category (`object_category`).

    Raises:
        BehaveFormatError: neither file exists.
    """
    folder = root / "objects" / category
    full = folder / f"{category}.obj"
    if full.is_file():
        return full
    simplified = sorted(folder.glob("*_f1000.ply"))
    if simplified:
        return simplified[0]
    raise BehaveFormatError(f"unknown object '{category}': no {full} nor {folder}/*_f1000.ply")


def read_sequence(root: str | Path, name: str, body: BodyModel | None = None) -> Sequence:
    """Read one BEHAVE sequence and convert it to REP-103.

    Args:
        root: the BEHAVE root folder, holding `sequences/<name>/` and `objects/`.
        name: the sequence folder's name (DateXX_SubYY_<object>_<action>).
        body: the body model the SMPL parameters are posed with; None: FreeBody.

    Returns:
        The sequence, stamped with BEHAVE's frame times (seconds), named `name`.

    Raises:
        BehaveFormatError: a fit file or info.json is missing, unreadable or inconsistent, or the
            object has no template file.
        ValueError: the template mesh cannot be read.
    """
    root = Path(root)
    body = body or FreeBody()
    seq_dir = root / "sequences" / name
    human_path, object_path = seq_dir / HUMAN_FILE, seq_dir / OBJECT_FILE
    human = _load_npz(human_path, HUMAN_KEYS)
    obj = _load_npz(object_path, OBJECT_KEYS)
    _check_finite(human_path, human, ("poses", "betas", "trans"))
    _check_finite(object_path, obj, ("angles", "trans"))

    t = len(human["frame_times"])
    if t < 2:
        raise BehaveFormatError(f"{human_path}: {t} frames in frame_times, need at least 2")
    shapes = {(human_path, "poses"): (t, None), (human_path, "trans"): (t, 3),
              (object_path, "angles"): (t, 3), (object_path, "trans"): (t, 3),
              (object_path, "frame_times"): (t,)}
    arrays = {human_path: human, object_path: obj}
    for (path, key), shape in shapes.items():
        got = arrays[path][key].shape
        if len(got) != len(shape) or got[0] != shape[0] or any(s is not None and g != s
                                                                for g, s in zip(got[1:], shape[1:])):
            raise BehaveFormatError(f"{path}: '{key}' has shape {got}, expected {shape[0]} frames "
                                    f"like {human_path.name}'s frame_times")
    if human["poses"].shape[1] < 3 * NUM_JOINTS:
        raise BehaveFormatError(f"{human_path}: 'poses' has {human['poses'].shape[1]} columns, "
                                f"need at least {3 * NUM_JOINTS}")
    stamps = parse_frame_times(human_path, human["frame_times"])
    if not np.array_equal(stamps, parse_frame_times(object_path, obj["frame_times"])):
        raise BehaveFormatError(f"{object_path}: frame_times differ from {human_path}")

    if human["betas"].ndim == 0 or human["betas"].size == 0:
        raise BehaveFormatError(f"{human_path}: 'betas' is empty (shape {human['betas'].shape})")
    betas = human["betas"].reshape(-1, human["betas"].shape[-1])[0].astype(np.float32)
    category = object_category(seq_dir)
    template_path = find_template(root, category)
    template, _ = load_template(template_path, category)

    m = BEHAVE_TO_REP103
    local = axis_angle_to_matrix(human["poses"][:, : 3 * NUM_JOINTS].reshape(t, NUM_JOINTS, 3))
    local[:, 0] = m @ local[:, 0]
    # SMPL: pelvis = rest pelvis + transl (the global rotation turns about the pelvis)
    pelvis = (human["trans"].astype(np.float64) + body.rest_joints(betas)[0]) @ m.T
    obj_rot = m @ axis_angle_to_matrix(obj["angles"].astype(np.float64))
    obj_trans = obj["trans"].astype(np.float64) @ m.T
    return build_sequence(name, stamps, local, pelvis, obj_rot, obj_trans, template, body, betas)

