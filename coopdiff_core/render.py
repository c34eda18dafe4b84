"""Pictures of one prediction window, as in the paper's figures.

History and ground-truth future are grey, the predicted future is in colour
(human blue, object orange), contacts are red: dots where the prediction
puts them, crosses on the ground-truth contact vertices. `render_png` draws
key frames side by side; `render_gif` animates the whole window. Both take
the world-frame `Prediction` made from `history_of(seq, start, cfg)`.

Figures are drawn on explicit Agg canvases, never through pyplot, so
importing this module does not change the backend of a program that has a GUI.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from coopdiff_core.body import JOINT, PARENTS
from coopdiff_core.data.windows import WindowConfig, frame_step
from coopdiff_core.files import write_atomic
from coopdiff_core.geometry import facing_yaw
from coopdiff_core.predictor import Prediction
from coopdiff_core.sequence import Sequence

GREY = "#8c8c8c"
LIGHT_GREY = "#bdbdbd"  # ground-truth object: still grey, but told apart from the body it touches
HUMAN = "#1f5fd0"
OBJECT = "#e8801a"
CONTACT = "#d01c1c"
OBJECT_POINTS = 400  # template vertices drawn per object: enough to read its shape, few enough to draw fast
KEY_STEP = 5         # the PNG shows every 5th future frame
OTHER_SAMPLE_ALPHA = 0.35  # samples after the first are drawn faint, to show spread without hiding sample 0
BONES = [(p, j) for j, p in enumerate(PARENTS) if p >= 0]


def window_frames(seq: Sequence, start: int, cfg: WindowConfig) -> np.ndarray:
    """Frame indices (history then future) of the window at `start`; ValueError when it does not fit."""
    # history_of takes consecutive frames, so the sequence must play at the method's own rate
    if frame_step(seq, cfg.fps) != 1:
        raise ValueError(f"sequence '{seq.name}' plays at {seq.fps:.1f} fps, the method predicts at {cfg.fps:g} fps")
    last = len(seq) - cfg.length
    if last < 0:
        raise ValueError(f"sequence '{seq.name}' has {len(seq)} frames, shorter than one window "
                         f"({cfg.past} history + {cfg.future} future frames)")
    if not 0 <= start <= last:
        raise ValueError(f"start frame {start} is out of range: windows of sequence '{seq.name}' "
                         f"start at frames 0 to {last}")
    return start + np.arange(cfg.length)


@dataclass
class Scene:
    """Everything drawn for one window, world frame; lists hold (C, 3) contact points per frame."""

    title: str
    past: int
    frame_period: float
    gt_joints: np.ndarray        # (T, 22, 3), history then future
    gt_object: np.ndarray        # (T, P, 3) posed template vertex subsample
    gt_contacts: list            # T arrays: posed template vertices in contact
    pred_joints: np.ndarray      # (K, Tf, 22, 3)
    pred_object: np.ndarray      # (K, Tf, P, 3)
    pred_contacts: list          # K lists of Tf arrays: predicted contact points with label > 0.5

    @property
    def samples(self) -> int:
        return len(self.pred_joints)

    def limits(self) -> tuple[np.ndarray, float]:
        """Centre and half-width of one cube holding every point, for equal axis scaling."""
        points = np.concatenate([a.reshape(-1, 3) for a in
                                 (self.gt_joints, self.gt_object, self.pred_joints, self.pred_object)])
        lo, hi = points.min(0), points.max(0)
        return (lo + hi) / 2, max(float((hi - lo).max()) / 2 * 1.05, 0.1)

    def azimuth(self) -> float:
        """Camera azimuth (degrees) seeing the person from their front left: objects are mostly held or
        pushed in front of the body, which a straight front view would hide behind them."""
        j = self.gt_joints[self.past - 1]
        return float(np.degrees(facing_yaw(j[JOINT["left_hip"]], j[JOINT["right_hip"]]))) + 60.0


def build_scene(seq: Sequence, start: int, cfg: WindowConfig, prediction: Prediction, method: str) -> Scene:
    frames = window_frames(seq, start, cfg)
    if prediction.joints.shape[1] != cfg.future:
        raise ValueError(f"prediction has {prediction.joints.shape[1]} future frames, the window {cfg.future}")
    verts = seq.template.vertices
    # a fixed random subset: mesh vertex order is often spatially clustered, so evenly spaced indices would not do
    keep = np.sort(np.random.default_rng(0).choice(len(verts), min(len(verts), OBJECT_POINTS), replace=False))
    gt_all = seq.template.posed(seq.object_rotation[frames], seq.object_translation[frames])
    pred_object = (np.einsum("ktab,pb->ktpa", prediction.object_rotation, verts[keep])
                   + prediction.object_translation[..., None, :])
    touching = prediction.contact_labels > 0.5
    pred_contacts = [[prediction.contact_points[k, t][touching[k, t]] for t in range(cfg.future)]
                     for k in range(len(touching))]
    return Scene(title=f"{seq.name}  |  start frame {start}  |  {method}", past=cfg.past,
                 frame_period=1.0 / cfg.fps, gt_joints=seq.joints[frames], gt_object=gt_all[:, keep],
                 gt_contacts=[gt_all[i][seq.contact_regions[f] >= 0] for i, f in enumerate(frames)],
                 pred_joints=prediction.joints, pred_object=pred_object, pred_contacts=pred_contacts)


def draw_frame(ax, joints: np.ndarray, object_points: np.ndarray, contacts: np.ndarray, colour: str,
               object_colour: str, contact_marker: str, alpha: float = 1.0) -> None:
    """One body as skeleton lines along PARENTS, its object as a vertex scatter, and contact points.

    Artists are stacked in drawing order (the axes must have computed_zorder off): where a
    prediction matches the ground truth exactly, it is the prediction that must show."""
    segments = [joints[[p, j]] for p, j in BONES]
    ax.scatter(*object_points.T, s=3, color=object_colour, alpha=alpha, linewidths=0, depthshade=False)
    ax.add_collection3d(Line3DCollection(segments, colors=colour, linewidths=2.2, alpha=alpha))
    if len(contacts):
        ax.scatter(*contacts.T, s=22 if contact_marker == "o" else 14, color=CONTACT, marker=contact_marker,
                   alpha=alpha, linewidths=1.2 if contact_marker == "x" else 0, depthshade=False)


def draw_window_frame(ax, scene: Scene, t: int, label: str) -> None:
    """Frame t of the window (0 = oldest history frame) in one 3D axes, prediction on top of ground truth."""
    ax.computed_zorder = False
    draw_frame(ax, scene.gt_joints[t], scene.gt_object[t], scene.gt_contacts[t], GREY, LIGHT_GREY, "x")
    if t >= scene.past:
        f = t - scene.past
        for k in range(scene.samples):
            draw_frame(ax, scene.pred_joints[k, f], scene.pred_object[k, f], scene.pred_contacts[k][f], HUMAN,
                       OBJECT, "o", alpha=1.0 if k == 0 else OTHER_SAMPLE_ALPHA)
    centre, half = scene.limits()
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.3)  # the default leaves wide margins
    ax.view_init(elev=15, azim=scene.azimuth())
    # no panes, grid or ticks: their greys would blend with the grey ground truth
    ax.set_axis_off()
    ax.set_title(label, fontsize=10)


def frame_label(scene: Scene, t: int) -> str:
    if t < scene.past:
        return f"history {t + 1}/{scene.past}"
    ahead = t - scene.past + 1
    return f"future +{ahead} ({ahead * scene.frame_period:.2f} s)"


def add_legend(fig: Figure, scene: Scene, ncol: int) -> None:
    prediction = "prediction" if scene.samples == 1 else f"prediction ({scene.samples} samples, first solid)"
    handles = [Line2D([], [], color=GREY, lw=2.2, label="history / ground truth"),
               Line2D([], [], color=HUMAN, lw=2.2, label=f"{prediction}: human"),
               Line2D([], [], color=OBJECT, marker="o", ls="", label=f"{prediction}: object"),
               Line2D([], [], color=CONTACT, marker="o", ls="", label="predicted contact"),
               Line2D([], [], color=CONTACT, marker="x", ls="", label="ground-truth contact")]
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8, frameon=False)


def render_png(scene: Scene, path: str | Path) -> None:
    """The last history frame and every KEY_STEP-th future frame, side by side."""
    future = len(scene.gt_joints) - scene.past
    keys = [scene.past - 1] + [scene.past - 1 + a for a in range(KEY_STEP, future + 1, KEY_STEP)]
    fig = Figure(figsize=(2.7 * len(keys), 3.6), dpi=110)
    FigureCanvasAgg(fig)
    for i, t in enumerate(keys):
        draw_window_frame(fig.add_subplot(1, len(keys), i + 1, projection="3d"), scene, t, frame_label(scene, t))
    fig.suptitle(scene.title, fontsize=11)
    add_legend(fig, scene, ncol=5)
    fig.subplots_adjust(left=0.0, right=1.0, top=0.86, bottom=0.1, wspace=0.0)
    write_atomic(path, fig.savefig)


def render_gif(scene: Scene, path: str | Path) -> None:
    """Every frame of the window in real time: history grey, then ground truth grey and the prediction."""
    fig = Figure(figsize=(5.0, 5.4), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=1.0, top=0.88, bottom=0.12)
    fig.suptitle(scene.title, fontsize=9)
    add_legend(fig, scene, ncol=2)
    writer = PillowWriter(fps=round(1.0 / scene.frame_period))

    def save(tmp: str) -> None:
        with writer.saving(fig, tmp, dpi=fig.dpi):
            for t in range(len(scene.gt_joints)):
                ax.cla()
                draw_window_frame(ax, scene, t, frame_label(scene, t))
                writer.grab_frame()

    write_atomic(path, save)


FORMATS = {".png": render_png, ".gif": render_gif}


def render_window(seq: Sequence, start: int, cfg: WindowConfig, prediction: Prediction, path: str | Path,
                  method: str) -> None:
    """Draw the window at `start` of `seq` and its prediction to `path` (.png or .gif)."""
    render = FORMATS.get(Path(path).suffix.lower())
    if render is None:
        raise ValueError(f"{path}: unsupported extension, expected one of {', '.join(FORMATS)}")
    render(build_scene(seq, start, cfg, prediction, method), path)
