"""Pictures of results, drawn with matplotlib (the ``figures`` extra).

matplotlib is imported inside the functions, so nothing else pays for it; the figures are
drawn on their own Agg canvas (no pyplot, no global backend) and written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot.files.results import write_atomic

COLOURS = {"none": "#1f77b4", "low": "#2ca02c", "medium": "#ff7f0e", "high": "#d62728"}


def have_matplotlib() -> bool:
    """Whether the ``figures`` extra (matplotlib) is installed."""
    import importlib.util

    return importlib.util.find_spec("matplotlib") is not None


def learning_curves(
    path: str | Path,
    steps: dict[str, np.ndarray],
    reached: dict[str, float],
    optimal: int | None,
    title: str,
) -> None:
    """Steps per trial of several methods, as a PNG at ``path``.

    ``steps[method]`` is ``(simulations, trials)``; each method gets one colour: its median
    over simulations as a line and its quartiles as a band, on a log scale. ``reached`` is
    the share (0..1) of each method's trials that reached the goal, shown in the legend (a
    short trial that stopped short of the goal is not a good one); a method whose trials
    mostly miss it is drawn dotted. ``optimal`` is drawn as a dashed black line underneath
    the methods, and each method has its own marker at staggered trials, so a method that
    sits on the optimum in every trial (D* Lite on a known map) or on another method's
    curve stays visible.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.2, 5.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for k, (method, s) in enumerate(steps.items()):
        trial = np.arange(1, s.shape[1] + 1)
        q1, med, q3 = np.percentile(s, [25, 50, 75], axis=0)
        colour = f"C{k % 10}"
        label = f"{method} ({100 * reached[method]:.0f} % of trials reach the goal)"
        ax.fill_between(trial, q1, q3, color=colour, alpha=0.2, lw=0)
        ls = "-" if reached[method] >= 0.5 else ":"
        n, m = len(steps), s.shape[1]
        every = max(1, m // 8)
        ax.plot(
            trial,
            med,
            color=colour,
            lw=1.5,
            ls=ls,
            label=label,
            marker=MARKERS[k % len(MARKERS)],
            ms=4,
            markevery=(k * every // max(1, n) % every, every),
            zorder=2 + k,
        )
    if optimal is not None:
        ax.axhline(
            optimal, color="k", ls="--", lw=0.9, label=f"optimal ({optimal} steps)", zorder=1
        )
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("steps (median; band: quartiles)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    write_atomic(path, buf.getvalue())


STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (1, 1)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
EXTRA = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")


def _level_colours(names: list[str]) -> list[str]:
    """A colour per level: the named levels' own, then distinct ones for scaled levels."""
    out, spare = [], iter(EXTRA * 4)
    for n in names:
        out.append(COLOURS[n] if n in COLOURS else next(spare))
    return out


def study_figure(doc: dict, path: str | Path) -> None:
    """``study.png``: learning curves, transfer, counts and agreement per noise level.

    Levels whose curves coincide (none, low and medium on ``key_door``) stay visible: each
    level has its own line style and markers at staggered trials, and the lines are drawn
    widest first. The legend sits below the panels, never over data; both step panels
    share one logarithmic axis, the counts panel is symmetric-log, the shares 0-100 %.
    """
    from matplotlib import ticker
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    levels = doc["levels"]
    optimal = doc["optimal_steps"]
    fig = Figure(figsize=(11, 8.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    names = [lv["level"] for lv in levels]
    colour = _level_colours(names)
    n_lv = len(levels)
    handles: dict[str, Any] = {}

    for ax, kind, title in (
        (axes[0, 0], "learning", "learning on the robot from scratch"),
        (axes[0, 1], "transfer", "driving the grid-learned field"),
    ):
        for i, (lv, c) in enumerate(zip(levels, colour, strict=True)):
            s = lv[kind]["steps"]
            n = len(s["median"])
            x = np.arange(1, n + 1)
            ax.fill_between(x, s["q1"], s["q3"], color=c, alpha=0.12, lw=0)
            every = max(1, n // 8)
            (line,) = ax.plot(
                x,
                s["median"],
                color=c,
                lw=1.2 + 1.6 * (n_lv - 1 - i) / max(1, n_lv - 1),  # widest first, underneath
                ls=STYLES[i % len(STYLES)],
                marker=MARKERS[i % len(MARKERS)],
                ms=4,
                markevery=(i * every // max(1, n_lv) % every, every),
                zorder=2 + i,
            )
            handles.setdefault(lv["level"], line)
        if kind == "learning":
            g = doc["grid"]["learning_steps"]["median"]
            (line,) = ax.plot(np.arange(1, len(g) + 1), g, color="k", lw=0.9, ls=":", zorder=9)
            handles.setdefault("grid (same seeds)", line)
        if optimal is not None:
            line = ax.axhline(optimal, color="k", ls="--", lw=0.8, zorder=1)
            handles.setdefault(f"optimal ({optimal})", line)
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(ticker.ScalarFormatter())
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
        ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
        ax.set_xlabel("trial")
        ax.set_ylabel("planner steps (median, quartiles)")
        ax.set_title(f"{title}, {doc['simulations']} simulations", fontsize=10)
    lo = min(a.get_ylim()[0] for a in axes[0])
    hi = max(a.get_ylim()[1] for a in axes[0])
    for a in axes[0]:  # one scale for both step panels
        a.set_ylim(lo, hi)

    ax = axes[1, 0]
    keys: tuple[str, ...] = ("deviations", "misreports", "collisions", "recoveries", "pushes")
    keys += tuple(k for k in ("localization_failures",) if k in levels[0]["transfer"]["per_trial"])
    width = 0.8 / n_lv
    x = np.arange(len(keys))
    for i, (lv, c) in enumerate(zip(levels, colour, strict=True)):
        per = lv["transfer"]["per_trial"]
        ax.bar(x + i * width, [per[k] for k in keys], width, color=c, hatch=None)
    ax.set_xticks(x + width * (n_lv - 1) / 2, [k.replace("_", "\n") for k in keys], fontsize=8)
    ax.set_yscale("symlog", linthresh=0.1)
    top = max(lv["transfer"]["per_trial"][k] for lv in levels for k in keys)
    ax.set_ylim(0, max(1.0, 2.0 * top))  # room above the tallest bar
    ax.set_ylabel("per transfer trial (mean, symmetric log)")
    ax.set_title("what went wrong while driving the grid-learned field", fontsize=10)

    ax = axes[1, 1]
    groups = (
        ("learning", "success_rate", "reached\n(learning)"),
        ("transfer", "success_rate", "reached\n(transfer)"),
        ("learning", "agreement", "same decisions\nas grid (learning)"),
        ("transfer", "agreement", "same decisions\nas grid (transfer)"),
    )
    x = np.arange(len(groups))
    for i, (lv, c) in enumerate(zip(levels, colour, strict=True)):
        vals = [lv[k][f] if f == "success_rate" else lv[k][f]["fraction"] for k, f, _ in groups]
        ax.bar(x + i * width, [100 * v for v in vals], width, color=c)
    ax.set_xticks(x + width * (n_lv - 1) / 2, [g[2] for g in groups], fontsize=8)
    ax.set_ylabel("%")
    ax.set_ylim(0, 100)
    ax.set_title("success and agreement with the grid", fontsize=10)

    fig.legend(
        list(handles.values()),
        list(handles),
        loc="lower center",
        ncol=min(len(handles), 8),
        fontsize=8,
        frameon=False,
    )
    fig.suptitle(
        f"{doc['world']}: the method on an imperfect robot (seed {doc['seed']})", fontsize=11
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    write_atomic(path, buf.getvalue())
