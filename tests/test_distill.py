"""coopdiff-distill: a student of fewer DDIM steps trained onto its teacher's samples, resumable, its
checkpoint carrying its own step count."""

import json
from pathlib import Path

import pytest
import torch

from coopdiff_core.cli.distill import main as distill_main
from coopdiff_core.cli.train import main as train_main
from coopdiff_core.data.windows import WindowDataset
from coopdiff_core.distill import DistillConfig, distillation_loss
from coopdiff_core.model.checkpoint import load_checkpoint

from .test_bags import handmade_sequence
from .test_train import TINY, bags, log_lines  # noqa: F401  (bags: the fixture)

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def teacher(bags, tmp_path_factory):  # noqa: F811
    run = tmp_path_factory.mktemp("teacher")
    train_main([str(bags), "--out", str(run), "--model-config", TINY, "--steps", "20", "4", "4", "--batch-size", "4",
                "--seed", "3"])
    return run / "model.safetensors"


def test_the_student_learns_to_land_where_the_teacher_lands(teacher):
    model, window_cfg, _ = load_checkpoint(teacher)
    ds = WindowDataset([handmade_sequence(60)], window_cfg)
    batch = {k: torch.stack([ds[i][k] for i in range(4)]) for k in ds[0]}
    cfg = DistillConfig(student_steps=1, teacher_steps=5, num_samples=2)
    student = load_checkpoint(teacher)[0]
    student.train()
    optim = torch.optim.Adam(student.parameters(), lr=1e-3)
    before = distillation_loss(model, student, batch, cfg, seed=0).item()
    for _ in range(40):  # one batch, one noise: the student fits the teacher's samples
        loss = distillation_loss(model, student, batch, cfg, seed=0)
        optim.zero_grad()
        loss.backward()
        optim.step()
    student.eval()
    assert distillation_loss(model, student, batch, cfg, seed=0).item() < 0.5 * before
    # the teacher is the reference: it is not trained
    assert all(not p.requires_grad or p.grad is None for p in model.parameters())


def test_distillation_resumes_and_the_student_records_its_steps(bags, teacher, tmp_path, monkeypatch):  # noqa: F811
    import coopdiff_core.distill as distill_module

    run = tmp_path / "student"
    args = [str(bags), "--teacher", str(teacher), "--out", str(run), "--student-steps", "2", "--steps", "4",
            "--batch-size", "2", "--num-samples", "2", "--save-every", "2", "--warmup-steps", "1"]
    real_loss, calls = distill_module.distillation_loss, []

    def interrupted_at_the_third_step(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_loss(*a, **k)

    monkeypatch.setattr(distill_module, "distillation_loss", interrupted_at_the_third_step)
    with pytest.raises(KeyboardInterrupt):
        distill_main(args)
    assert torch.load(run / "resume.pt", weights_only=True)["step"] == 2 and not (run / "model.safetensors").exists()
    calls.clear()
    distill_main(args)  # continues from step 2: two steps more
    assert len(calls) == 2 and [e["step"] for e in log_lines(run)] == [4]
    student, _, info = load_checkpoint(run / "model.safetensors")
    teacher_model, _, teacher_info = load_checkpoint(teacher)
    assert info["sampling_steps"] == 2 and info["teacher_steps"] == 5 and info["command"].startswith("coopdiff-distill")
    assert info["contact_support"] == teacher_info["contact_support"]  # the fallback's trust carries over
    assert student.cfg == teacher_model.cfg
    with pytest.raises(SystemExit):  # other settings in the same folder: refused, not mixed
        distill_main(args[:-1] + ["2"])


def test_bad_distillation_settings_are_one_line_errors(bags, teacher, tmp_path, capsys):  # noqa: F811
    with pytest.raises(SystemExit) as exc:
        distill_main([str(bags), "--teacher", str(teacher), "--out", str(tmp_path / "s"), "--student-steps", "5"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "student_steps must be at least 1 and fewer than teacher_steps (5)" in err
    with pytest.raises(SystemExit) as exc:
        distill_main([str(bags), "--teacher", str(tmp_path / "missing.safetensors"), "--out", str(tmp_path / "s")])
    assert exc.value.code == 2 and "missing.safetensors: checkpoint not found" in capsys.readouterr().err
    recipe = tmp_path / "r.yaml"
    recipe.write_text(json.dumps({"bags": [{"path": str(bags), "weight": 1}], "stages": [1]}))
    with pytest.raises(SystemExit) as exc:
        distill_main(["--recipe", str(recipe)])
    assert exc.value.code == 2 and "unknown recipe keys ['stages']" in capsys.readouterr().err


def test_the_embedded_checkpoint_is_the_student_recipe_of_its_teacher():
    import yaml

    from coopdiff_core.predictor import EMBEDDED_CHECKPOINT, TEACHER_CHECKPOINT, Predictor

    recipe = yaml.safe_load((REPO / "configs" / "student.yaml").read_text())
    student, _, info = load_checkpoint(EMBEDDED_CHECKPOINT)
    teacher, _, teacher_info = load_checkpoint(TEACHER_CHECKPOINT)
    assert student.cfg == teacher.cfg and info["contact_support"] == teacher_info["contact_support"]
    assert info["sampling_steps"] == recipe["student_steps"] == 1 and info["teacher_steps"] == recipe["teacher_steps"]
    assert {k: info["distill_config"][k] for k in ("steps", "seed", "batch_size", "num_samples", "lr")} == \
        {k: recipe[k] for k in ("steps", "seed", "batch_size", "num_samples", "lr")}
    assert Predictor.from_checkpoint(None).method.steps == 1 and Predictor.from_checkpoint("teacher").method.steps == 5
