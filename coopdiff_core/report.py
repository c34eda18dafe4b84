"""Evaluation results as a markdown table and a plot of error against future frame."""

from __future__ import annotations

from pathlib import Path

from coopdiff_core.files import write_atomic

COLUMNS = ("mpjpe_h_mm", "mpjpe_o_mm", "trans_mm", "rot_q1e3", "rot_deg", "pene_permille", "contact_dist_mm",
           "contact_precision", "contact_recall")


def markdown_table(result: dict, title: str = "") -> str:
    methods = result["methods"]
    extra = sorted({k for m in methods.values() for k in m if "_best_of_" in k and k.startswith("mpjpe_h")})
    cols = list(COLUMNS) + extra
    lines = [f"**{title}**" if title else "", f"{result['windows']} windows", "",
             "| method | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for name, m in methods.items():
        lines.append(f"| {name} | " + " | ".join(_fmt(m.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    if v is None or v != v:
        return "-"
    return f"{v:.3f}" if abs(v) < 1.5 else f"{v:.1f}"


def plot_curves(result: dict, path: str | Path, frame_period: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for name, curve in result["curves"].items():
        for ax, key in zip(axes, ("mpjpe_h_mm", "trans_mm")):
            t = [(i + 1) * frame_period for i in range(len(curve[key]))]
            ax.plot(t, curve[key], label=name)
    for ax, label in zip(axes, ("human MPJPE (mm)", "object translation error (mm)")):
        ax.set_xlabel("time ahead (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110))
    finally:
        plt.close(fig)
