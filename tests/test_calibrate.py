"""coopdiff-calibrate and coopdiff-evaluate --coverage: the regions calibrated on bags, stored in the
checkpoint's info as plain data, and scored per future frame with constant velocity's beside them."""

import json

import pytest

from coopdiff_core.cli.calibrate import main as calibrate_main
from coopdiff_core.cli.evaluate import main as evaluate_main
from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.predictor import Predictor
from coopdiff_core.regions import COVERAGES

from .test_distill import teacher  # noqa: F401  (the fixture)
from .test_train import bags  # noqa: F401  (the fixture)

pytestmark = pytest.mark.integration


def test_calibrated_regions_travel_in_the_checkpoint_and_are_scored_per_frame(bags, teacher, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "calibrated.safetensors"
    calibrate_main([str(bags), "--split", "all", "--checkpoint", str(teacher), "--out", str(out), "--stride", "2"])
    model, _, info = load_checkpoint(out)
    regions = info["regions"]
    assert set(regions) >= {"model", "constant_velocity"} and regions["split"] == "all"
    assert regions["model"]["windows"] == regions["constant_velocity"]["windows"] >= 20
    assert len(regions["model"]["body"]) == len(COVERAGES) and len(regions["model"]["body"][0]) == model.cfg.window.future
    original = load_checkpoint(teacher)[0]  # the tensors are the teacher's, unchanged
    assert all((a == b).all() for a, b in zip(model.state_dict().values(), original.state_dict().values()))
    assert Predictor.from_checkpoint(out).regions["model"] == regions["model"]

    result_path = tmp_path / "eval.json"
    evaluate_main([str(bags), "--split", "all", "--methods", "constant_velocity", f"m={out}", f"guarded={out}",
                   "--coverage", "0.9", "--coverage-stride", "2", "--json", str(result_path)])
    methods = json.loads(result_path.read_text())["methods"]
    for name in ("constant_velocity", "m", f"guarded={out}"):  # the guarded output: each part's region as published
        for part in ("body", "object"):
            coverage, radius = methods[name]["coverage"][part], methods[name]["radius_mm"][part]
            assert len(coverage) == len(radius) == model.cfg.window.future
            assert all(0 <= c <= 1 for c in coverage) and all(r >= 0 for r in radius)
    # scored on the windows it was calibrated on (half of them fitted the scale): near the coverage asked for
    assert sum(methods["m"]["coverage"]["body"]) / len(methods["m"]["coverage"]["body"]) >= 0.8
    assert "regions at coverage 0.9" in capsys.readouterr().out


def test_a_checkpoint_without_regions_is_a_one_line_error(bags, teacher, tmp_path, capsys):  # noqa: F811
    with pytest.raises(SystemExit) as exc:
        evaluate_main([str(bags), "--split", "all", "--methods", f"m={teacher}", "--coverage", "0.9",
                       "--json", str(tmp_path / "e.json")])
    assert exc.value.code == 2 and "holds no region calibration (run coopdiff-calibrate)" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        calibrate_main([str(bags), "--split", "all", "--checkpoint", str(tmp_path / "none.safetensors"),
                        "--out", str(tmp_path / "o.safetensors")])
    assert exc.value.code == 2 and "checkpoint not found" in capsys.readouterr().err
