"""The benchmark charts, drawn with matplotlib, each a PNG and a PDF beside it
(``figure.save``): line charts against the robot count N (``vtpc-bench scale``), grouped bars
per category (``vtpc-bench suite``) and the sweep's two panels, success and the path-length
distribution (``vtpc-bench sweep``). Series take ``palette.CHART_COLOURS`` in order."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Patch
from matplotlib.ticker import FixedLocator, NullLocator

from vtpc.tools.viz.figure import PX, figure, save
from vtpc.tools.viz.palette import CHART_COLOURS, mpl

Series = Sequence[tuple[str, Sequence[float]]]  # (legend, one value per x or group)


def _colour(s: int) -> tuple[float, float, float]:
    return mpl(CHART_COLOURS[s % len(CHART_COLOURS)])


def nice(v: float) -> float:
    """The smallest of 1, 2, 5 x 10^k at or above v (1 for v <= 0): a y axis's top."""
    if v <= 0:
        return 1.0
    e = 10.0 ** math.floor(math.log10(v))
    return next(m * e for m in (1.0, 2.0, 5.0, 10.0) if m * e >= v * (1 - 1e-12))


# --- line charts against N (vtpc-bench scale) ----------------------------------------------


def chart(
    rows: Sequence[dict[str, Any]],
    panels: Sequence[tuple[str, list[tuple[str, str]]]],
    out: Path,
    title: str,
) -> Path:
    """Small multiples: one line chart per panel ``(title, [(row key, legend)])``, x = the
    rows' ``n`` (log scale, a tick at each N), y from 0 to ``nice`` of the largest value
    (``vtpc-bench scale``'s figures). A missing value counts as 0."""
    cols = 2 if len(panels) > 1 else 1
    nrows = math.ceil(len(panels) / cols)
    ns = [float(r["n"]) for r in rows]
    with figure(cols * 460, nrows * 260 + 30) as fig:
        fig.suptitle(title, x=0.01, ha="left")
        grid = fig.add_gridspec(nrows, cols, top=1 - 70 / (nrows * 260 + 30), hspace=0.55)
        for k, (ptitle, series) in enumerate(panels):
            ax = fig.add_subplot(grid[k // cols, k % cols])
            values = [(label, [float(r.get(key) or 0.0) for r in rows]) for key, label in series]
            _lines(ax, ptitle, ns, values)
        return save(fig, out)


def _lines(ax: Axes, title: str, ns: Sequence[float], series: Series) -> None:
    for s, (label, ys) in enumerate(series):
        ax.plot(ns, ys, color=_colour(s), linewidth=2 * PX, marker="o", markersize=4, label=label)
    ax.set_xscale("log", base=2)
    ax.xaxis.set_major_locator(FixedLocator(ns))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.set_xticklabels([f"{n:g}" for n in ns])
    ax.set_ylim(0, nice(max([v for _, ys in series for v in ys] + [0.0])))
    ax.set_xlabel("N robots (log scale)", labelpad=1)
    ax.set_title(title, loc="left")
    ax.grid(axis="y", linewidth=PX, color="0.88")
    ax.legend(loc="best", frameon=False)


# --- grouped bars per category (vtpc-bench suite, sweep) ------------------------------------


def _bars(ax: Axes, groups: Sequence[str], series: Series, ymax: float) -> None:
    """One group of bars per category, one bar per series (its legend in the axes' legend),
    y from 0 to ``ymax``; values are clipped into that range."""
    width = 0.8 / max(1, len(series))
    x = np.arange(len(groups))
    for s, (label, values) in enumerate(series):
        v = np.clip(np.asarray(values, dtype=float), 0.0, ymax)
        ax.bar(x - 0.4 + (s + 0.5) * width, v, width * 0.9, color=_colour(s), label=label)
    ax.set_xticks(x, list(groups), rotation=30 if len(groups) > 6 else 0, ha="right")
    if len(groups) <= 6:
        for t in ax.get_xticklabels():
            t.set_horizontalalignment("center")
    ax.set_xlim(-0.5, len(groups) - 0.5)
    ax.set_ylim(0, ymax)
    ax.grid(axis="y", linewidth=PX, color="0.88")
    ax.set_axisbelow(True)


def bars(
    groups: Sequence[str],
    series: Series,
    out: Path,
    title: str,
    ymax: float = 1.0,
) -> Path:
    """One group of bars per category of ``groups``, one bar per ``(legend, values)`` series
    (values in group order, y from 0 to ``ymax``). ``chart`` draws lines against a numeric,
    log-scaled N; categories such as scenario families need bars."""
    plot_w = max(300, len(groups) * (len(series) * 14 + 18))  # [px] 14 px a bar, 18 a gap
    with figure(55 + plot_w + 20, 360) as fig:
        ax = fig.add_axes((55 / (plot_w + 75), 70 / 360, plot_w / (plot_w + 75), 240 / 360))
        _bars(ax, groups, series, ymax)
        ax.set_title(title, loc="left", pad=18)
        ax.legend(loc="lower left", bbox_to_anchor=(0, 1.0), ncol=len(series), frameon=False)
        return save(fig, out)


# --- the sweep's picture (vtpc-bench sweep) -------------------------------------------------


def sweep(
    groups: Sequence[str],
    planners: Sequence[str],
    success: Mapping[tuple[str, str], float],
    ratios: Mapping[tuple[str, str], Sequence[float]],
    out: Path,
    title: str,
) -> Path:
    """Two panels over the same ``groups`` (one per ``--set`` combination, a line per key)
    and ``planners``
    (one colour each): the success per (group, planner), the fraction of runs in which every
    robot reached, as bars; and the distribution of path length / straight line over the
    robots that reached, as box plots (median, quartiles, whiskers at 1.5 IQR, outliers)."""
    longest = max((len(line) for g in groups for line in g.splitlines()), default=0)
    # [px] each panel: 22 px a planner's bar or box and 24 a gap, or 7 px a label's character
    plot_w = max(260, len(groups) * max(len(planners) * 22 + 24, 7 * longest))
    w = 2 * plot_w + 150
    with figure(w, 380) as fig:
        fig.suptitle(title, x=0.01, ha="left")
        left = fig.add_axes((55 / w, 70 / 380, plot_w / w, 250 / 380))
        series = [(pl, [success.get((g, pl), 0.0) for g in groups]) for pl in planners]
        _bars(left, groups, series, 1.0)
        left.set_title("success (every robot reached)", loc="left")
        right = fig.add_axes(((plot_w + 125) / w, 70 / 380, plot_w / w, 250 / 380))
        _boxes(right, groups, planners, ratios)
        right.set_title("path / straight line (robots that reached)", loc="left")
        fig.legend(
            [Patch(color=_colour(s)) for s in range(len(planners))],
            list(planners),
            loc="upper right",
            ncol=len(planners),
            frameon=False,
        )
        return save(fig, out)


def _boxes(
    ax: Axes,
    groups: Sequence[str],
    planners: Sequence[str],
    values: Mapping[tuple[str, str], Sequence[float]],
) -> None:
    width = 0.8 / max(1, len(planners))
    top = 1.0
    for s, pl in enumerate(planners):
        for g, name in enumerate(groups):
            v = list(values.get((name, pl), []))
            if not v:
                continue
            top = max(top, max(v))
            c = _colour(s)
            ax.boxplot(
                [v],
                positions=[g - 0.4 + (s + 0.5) * width],
                widths=width * 0.8,
                patch_artist=True,
                manage_ticks=False,
                boxprops={"facecolor": (*c, 0.35), "edgecolor": c},
                medianprops={"color": c, "linewidth": 2 * PX},
                whiskerprops={"color": c},
                capprops={"color": c},
                flierprops={"markeredgecolor": c, "markersize": 3},
            )
    ax.set_xticks(np.arange(len(groups)), list(groups))
    ax.set_xlim(-0.5, len(groups) - 0.5)
    ax.set_ylim(1.0, 1.0 + 1.05 * (top - 1.0) if top > 1.0 else 1.1)
    ax.grid(axis="y", linewidth=PX, color="0.88")
