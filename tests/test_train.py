"""coopdiff-train: three stages, JSONL log, resume, and DistributedDataParallel on CPU (gloo)."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from coopdiff_core.model.checkpoint import load_checkpoint
from coopdiff_core.io.bags import write_sequence_bag
from coopdiff_core.cli.train import main as train_main

from .test_bags import handmade_sequence

pytestmark = pytest.mark.integration

TINY = json.dumps(dict(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4, object_points=32))
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    seq = handmade_sequence(60)
    for name in ("synth_s0_0000_box_lift", "synth_s0_0001_box_lift", "synth_s1_0000_box_lift"):
        seq.name = name
        write_sequence_bag(seq, root / name)
    return root


def log_lines(run):
    return [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]


def test_three_stages_log_and_resume(bags, tmp_path):
    run = tmp_path / "run"
    args = [str(bags), "--out", str(run), "--model-config", TINY, "--steps", "6", "4", "4", "--batch-size", "4"]
    train_main(args + ["--stages", "1"])
    assert [(e["stage"], e["step"]) for e in log_lines(run)] == [(1, 6)]
    train_main(args)  # resumes after stage 1: runs stages 2 and 3 only
    entries = log_lines(run)
    assert [(e["stage"], e["step"]) for e in entries] == [(1, 6), (2, 4), (3, 4)]
    assert all({"total", "human", "object", "consistency", "lr"} <= set(e) for e in entries)
    model, window_cfg, info = load_checkpoint(run / "model.safetensors")
    assert model.use_him and model.cfg.width == 32 and info["stages"] == [1, 2, 3]
    assert info["sequences"] == 2  # the train split only (seed 0)
    assert info["command"].startswith("coopdiff-train ")
    support = info["contact_support"]  # the regions its training histories touched
    assert len(support) == 22 and all(0 <= s <= 1 for s in support) and max(support) > 0
    train_main(args)  # everything done: nothing more is trained
    assert len(log_lines(run)) == 3


def test_resume_refuses_another_config(bags, tmp_path):
    run = tmp_path / "run"
    base = [str(bags), "--out", str(run), "--steps", "2", "1", "1", "--batch-size", "4", "--stages", "1"]
    train_main(base + ["--model-config", TINY])
    with pytest.raises(SystemExit) as exc:
        train_main(base + ["--model-config", json.dumps({**json.loads(TINY), "width": 16})])
    assert exc.value.code == 2


def test_init_starts_from_a_checkpoint_of_the_same_network(bags, tmp_path, capsys):
    base = [str(bags), "--model-config", TINY, "--steps", "3", "1", "2", "--batch-size", "4"]
    train_main(base + ["--out", str(tmp_path / "first")])
    first = tmp_path / "first" / "model.safetensors"
    # lr 0: stage 3 moves nothing, so the result is the checkpoint it started from
    train_main(base + ["--out", str(tmp_path / "again"), "--init", str(first), "--stages", "3", "--lr", "0"])
    start = load_checkpoint(first)[0].state_dict()
    again = load_checkpoint(tmp_path / "again" / "model.safetensors")[0].state_dict()
    assert all(torch.equal(start[k], again[k]) for k in start)
    # a fine-tune may change the loss, not the network
    loss_only = json.dumps({**json.loads(TINY), "loss": {"object": 2.0, "consistency": 0.5}})
    train_main([str(bags), "--model-config", loss_only, "--steps", "1", "1", "1", "--batch-size", "4",
                "--out", str(tmp_path / "new_loss"), "--init", str(first), "--stages", "3"])
    assert load_checkpoint(tmp_path / "new_loss" / "model.safetensors")[0].cfg.loss.object == 2.0
    with pytest.raises(SystemExit) as exc:  # another network
        train_main([str(bags), "--model-config", json.dumps({**json.loads(TINY), "width": 16}), "--steps", "1", "1",
                    "1", "--batch-size", "4", "--out", str(tmp_path / "other"), "--init", str(first), "--stages", "3"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "another config" in err and "width" in err and "lambda" not in err


def test_no_train_sequences(tmp_path, capsys):
    with pytest.raises(SystemExit):
        train_main([str(tmp_path), "--out", str(tmp_path / "run")])
    assert "no bags found" in capsys.readouterr().err


def test_distributed_data_parallel_two_processes(bags, tmp_path):
    run = tmp_path / "ddp"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "coopdiff_core.cli.train", str(bags), "--out", str(run), "--model-config", TINY,
           "--steps", "3", "2", "2", "--batch-size", "2"]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own process group, so a hang kills the workers too
    try:
        _, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    assert proc.returncode == 0, err[-3000:]
    _, _, info = load_checkpoint(run / "model.safetensors")
    assert info["world_size"] == 2
    assert [(e["stage"], e["step"]) for e in log_lines(run)] == [(1, 3), (2, 2), (3, 2)]


def test_weighted_bag_folders_and_snapshots(tmp_path, capsys):
    from coopdiff_core.data.windows import WindowConfig, WindowDataset
    from coopdiff_core.train import EndlessWeightedSampler

    seq = handmade_sequence(60)
    long_seq = handmade_sequence(200)
    cfg = WindowConfig()
    ds = WindowDataset([seq, long_seq], cfg, groups=[0, 1], group_weights=[3.0, 1.0])
    sampler = iter(EndlessWeightedSampler(torch.as_tensor(ds.window_weights), torch.Generator().manual_seed(0)))
    drawn = [next(sampler) for _ in range(8000)]
    first = sum(ds.index[i][0] == 0 for i in drawn) / len(drawn)
    assert abs(first - 0.75) < 0.03  # the short folder drawn three times as often, whatever its size

    folders = []
    for i, frames in enumerate((60, 120)):
        s = handmade_sequence(frames)
        s.name = f"synth_s0_000{i}_box_lift"
        folders.append(write_sequence_bag(s, tmp_path / f"folder{i}" / s.name).parent)
    run = tmp_path / "run"
    train_main([str(folders[0]), str(folders[1]), "--weights", "1", "2", "--out", str(run), "--model-config", TINY,
                "--variant", "baseline", "--steps", "4", "0", "0", "--batch-size", "2", "--snapshot-every", "2"])
    assert (run / "model.safetensors").is_file() and (run / "model_stage1_step2.safetensors").is_file()
    with pytest.raises(SystemExit) as exc:
        train_main([str(folders[0]), str(folders[1]), "--weights", "1", "--out", str(tmp_path / "r2")])
    assert exc.value.code == 2 and "2 bag folders" in capsys.readouterr().err


def test_a_recipe_file_gives_the_options_and_the_command_line_wins(bags, tmp_path, capsys):
    recipe = tmp_path / "recipe.yaml"
    run = tmp_path / "from_recipe"
    recipe.write_text(f"bags:\n  - {{path: {bags}, weight: 1}}\nvariant: baseline\nsteps: [3, 0, 0]\nbatch_size: 2\n"
                      f"seed: 4\nmodel_config: {TINY}\nout: {run}\n")
    train_main(["--recipe", str(recipe)])
    model, _, info = load_checkpoint(run / "model.safetensors")
    assert model.cfg.variant == "baseline" and model.cfg.width == 32
    assert info["recipe"]["seed"] == 4 and [(e["stage"], e["step"]) for e in log_lines(run)] == [(1, 3)]
    other = tmp_path / "overridden"
    train_main(["--recipe", str(recipe), "--out", str(other), "--steps", "2", "0", "0"])
    assert [(e["stage"], e["step"]) for e in log_lines(other)] == [(1, 2)]
    recipe.write_text(recipe.read_text() + "learning_rate: 0.1\n")
    with pytest.raises(SystemExit) as exc:
        train_main(["--recipe", str(recipe)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "unknown recipe keys ['learning_rate']" in err and str(recipe) in err


def test_the_shipped_recipe_builds_the_teachers_network():
    from coopdiff_core.cli.train import SIZES, recipe_defaults
    from coopdiff_core.model.coopdiff import ModelConfig
    from coopdiff_core.predictor import TEACHER_CHECKPOINT

    recipe = recipe_defaults(str(REPO / "configs" / "shipped.yaml"))
    base = SIZES[recipe["size"]](variant=recipe["variant"]).to_dict()
    cfg = ModelConfig.from_dict({**base, **json.loads(recipe["model_config"])})
    shipped, _, info = load_checkpoint(TEACHER_CHECKPOINT)
    assert cfg == shipped.cfg
    assert info["recipe"]["steps"] == recipe["steps"] and info["recipe"]["seed"] == recipe["seed"]
