"""Evaluation results as a markdown table and a plot of error against future frame;
benchmark results as a table and a plot of latency against accuracy."""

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
    for name, m in methods.items():
        if "windows_body_on_cv" in m:
            lines.append(f"\n{name}: constant velocity's body published in {m['windows_body_on_cv']} and its object "
                         f"in {m['windows_object_on_cv']} of {result['windows']} windows; "
                         f"{m['unsupported_histories']} of {m['stream_histories']} stream histories touched "
                         f"contact regions unseen in training; {m['fallback_switches']} fallback switches")
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    if v is None or v != v:
        return "-"
    return f"{v:.3f}" if abs(v) < 1.5 else f"{v:.1f}"


def _two_panels():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    return plt, fig, axes


def _save(plt, fig, axes, path: str | Path) -> None:
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110))
    finally:
        plt.close(fig)


def plot_curves(result: dict, path: str | Path, frame_period: float) -> None:
    plt, fig, axes = _two_panels()
    for name, curve in result["curves"].items():
        for ax, key in zip(axes, ("mpjpe_h_mm", "trans_mm")):
            t = [(i + 1) * frame_period for i in range(len(curve[key]))]
            ax.plot(t, curve[key], label=name)
    for ax, label in zip(axes, ("human MPJPE (mm)", "object translation error (mm)")):
        ax.set_xlabel("time ahead (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    _save(plt, fig, axes, path)


def performance_table(bench: dict) -> str:
    """`coopdiff-bench` rows as markdown."""
    cols = ("config", "sampler", "steps", "samples", "p50_ms", "p95_ms", "predictions", "gflop", "mpjpe_h_mm",
            "trans_mm")
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in bench["predictor"]:
        lines.append("| " + " | ".join("-" if row.get(c) is None else str(row.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def plot_tradeoff(bench: dict, path: str | Path) -> None:
    """Latency (log) against accuracy of the shipped model's rows, one line per K."""
    plt, fig, axes = _two_panels()
    rows = [r for r in bench["predictor"] if r["config"] == "shipped" and r["mpjpe_h_mm"] is not None]
    for k in sorted({r["samples"] for r in rows}):
        mine = sorted((r for r in rows if r["samples"] == k), key=lambda r: r["p50_ms"])
        for ax, key in zip(axes, ("mpjpe_h_mm", "trans_mm")):
            ax.plot([r["p50_ms"] for r in mine], [r[key] for r in mine], "o-", label=f"K = {k}")
            for r in mine:
                ax.annotate(f"{r['sampler']} {r['steps']}", (r["p50_ms"], r[key]), fontsize=7)
    for ax, label in zip(axes, ("human MPJPE (mm), sample 0", "object translation error (mm), sample 0")):
        ax.set_xscale("log")
        ax.set_xlabel("p50 latency per prediction (ms)")
        ax.set_ylabel(label)
        ax.axvline(33.3, color="grey", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    _save(plt, fig, axes, path)
