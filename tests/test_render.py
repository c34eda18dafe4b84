"""coopdiff-render: valid PNG and GIF pictures of one window, and one clear error line for bad input."""

from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from coopdiff_core.data.windows import WindowConfig
from coopdiff_core.model.checkpoint import save_checkpoint
from coopdiff_core.model.coopdiff import CoopDiff, ModelConfig
from coopdiff_core.render import GREY, HUMAN
from coopdiff_core.io.bags import write_sequence_bag
from coopdiff_core.cli.render import main

from .test_bags import handmade_sequence

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("render_bags")
    seq = handmade_sequence(40)
    return {"good": write_sequence_bag(seq, root / "handmade"),
            "short": write_sequence_bag(handmade_sequence(20), root / "short"),
            "60fps": write_sequence_bag(replace(seq, stamps=seq.stamps / 2), root / "fast")}


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """An untrained model: enough to exercise the diffusion path, nothing about its quality."""
    model = CoopDiff(ModelConfig(width=32, heads=2, encoder_layers=1, decoder_layers=1, contact_tokens=4,
                                 window=WindowConfig(object_points=32)))
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.safetensors", model)


def colour_pixels(rgb: np.ndarray, hex_colour: str, tolerance: int = 30) -> int:
    """Pixels within `tolerance` per channel of the colour (the cores of lines, not their antialiased edges)."""
    target = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(rgb.astype(int) - target) <= tolerance).all(-1).sum())


def test_png_history_grey_prediction_coloured(bags, tmp_path, capsys):
    out = tmp_path / "window.png"
    main([str(bags["good"]), "--method", "constant_velocity", "--out", str(out)])
    assert f"wrote {out}" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["window.png"], "no temporary file may be left behind"
    with Image.open(out) as im:
        assert im.format == "PNG"
        assert 1000 <= im.width <= 3000 and 300 <= im.height <= 800
        rgb = np.asarray(im.convert("RGB"))
    # six panels side by side (last history frame, then +5 .. +25); look inside each, clear of titles and legend
    h, w = rgb.shape[:2]
    panels = [rgb[int(0.15 * h):int(0.85 * h), int((i + 0.1) * w / 6):int((i + 0.9) * w / 6)] for i in range(6)]
    assert colour_pixels(panels[0], GREY) > 300, "the history body is drawn in grey"
    assert colour_pixels(panels[0], HUMAN) == 0, "nothing is predicted at the last history frame"
    for panel in panels[1:]:
        assert colour_pixels(panel, HUMAN) > 300, "each future panel shows the predicted body in colour"


def test_gif_from_a_checkpoint(bags, tiny_checkpoint, tmp_path):
    out = tmp_path / "window.gif"
    main([str(bags["good"]), "--start", "5", "--method", f"tiny={tiny_checkpoint}", "--out", str(out),
          "--num-samples", "2", "--sampling-steps", "2", "--seed", "3"])
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == WindowConfig().length, "one picture per history and future frame"


@pytest.mark.parametrize("bag, args, message", [
    ("good", ["--start", "6"], "start frame 6 is out of range"),
    ("good", ["--start", "-1"], "start frame -1 is out of range"),
    ("short", [], "shorter than one window"),
    ("60fps", ["--start", "0"], "plays at 60.0 fps, the method predicts at 30 fps"),
    ("missing", [], "not a rosbag2 directory"),
    ("good", ["--method", "nonsense"], "method 'nonsense'"),
    ("good", ["--method", "x=/no/such.safetensors"], "checkpoint not found"),
    ("good", ["--num-samples", "0"], "num_samples must be at least 1"),
])
def test_bad_input(bags, tmp_path, capsys, bag, args, message):
    out = tmp_path / "window.png"
    path = bags.get(bag, tmp_path / "no_bag_here")
    argv = [str(path), "--method", "constant_velocity", "--out", str(out)] + args  # a later --method wins
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_unsupported_extension(bags, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(bags["good"]), "--method", "constant_velocity", "--out", str(tmp_path / "window.jpg")])
    assert exc.value.code == 2
    assert "unsupported extension '.jpg'" in capsys.readouterr().err
