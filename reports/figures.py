"""Figures in the paper's style, drawn with matplotlib (Agg canvas) and seaborn styling.

* score vs. eps (Figure 2 A-C): one panel per (task, noise, pairs) with at least two eps
  values; one line per label with a shaded ±std band (std over seeds, ddof=0, as in the
  tables); the noisy demonstrator's own normalised score as a grey dashed line and band.
* score vs. number of pairs (Figure 2 D): one panel per (task, noise, eps) with at least two
  pair counts; log x axis.
* bars (Table 2 ablation): one group per task, one bar per label with ±std error bars and the
  paper's values as black markers; drawn for ``table2`` and for any suite with neither curve.
* performance profiles (rliable): the fraction of runs whose score exceeds tau, per label,
  over every problem of the suite, with 95% stratified-bootstrap bands; labels of several
  information groups are named with their group and drawn in one line style per group.

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot, no global backend change)
and saved as PNG and PDF through a temporary file and a rename.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from reports import paper
from reports.aggregate import group_rank, label_groups
from reports.canvas import FigureFile, palette, panel_grid, save
from reports.tables import DEMONSTRATOR, fmt_setting, group_heading, mixed, order_labels


def curve_panels(agg: pd.DataFrame, x: str) -> list[tuple[tuple, pd.DataFrame]]:
    """Panels for a score-vs-``x`` figure (``x`` = "eps" or "n_pairs") with ≥2 x values.

    A panel is fixed by the other setting coordinates: (task, noise, n_pairs) for eps,
    (task, noise, eps) for pairs. Pooled data (eps NaN) never enters an eps axis.
    """
    fixed = ["task", "noise", "n_pairs" if x == "eps" else "eps"]
    data = agg.dropna(subset=[x])
    panels = []
    for key, g in data.groupby(fixed, dropna=False, sort=True):
        if g[x].nunique() >= 2:
            panels.append((key, g))
    order = {t: i for i, t in enumerate(paper.task_order(set(agg["task"])))}
    return sorted(panels, key=lambda kg: (order[kg[0][0]], *map(str, kg[0][1:])))


def _panel_title(x: str, key: tuple) -> str:
    task, noise, other = key
    if x == "eps":
        return f"{task}, {noise}, N={fmt_setting('n_pairs', other)}"
    return f"{task}, {noise}, eps={fmt_setting('eps', other)}"


def curve_figure(agg: pd.DataFrame, suite: str, x: str, out_dir: Path) -> FigureFile | None:
    """Score vs. ``x`` ("eps" or "n_pairs") for ``suite``; None when no panel has 2 x values."""
    sub = agg[agg["suite"] == suite]
    panels = curve_panels(sub, x)
    if not panels:
        return None
    labels = paper.label_order(set(sub["label"]), suite)
    colors = palette(labels)
    fig, axes = panel_grid(len(panels))
    handles: dict[str, object] = {}
    for ax, (key, g) in zip(axes, panels, strict=True):
        demo = (g.dropna(subset=["demonstrator_mean"]).groupby(x)
                .agg(mean=("demonstrator_mean", "mean"), std=("demonstrator_std", "mean"))
                .reset_index().sort_values(x))
        if len(demo):
            xs, m, s = demo[x].to_numpy(float), demo["mean"].to_numpy(float), demo["std"]
            s = np.nan_to_num(s.to_numpy(float))
            (line,) = ax.plot(xs, m, color="0.45", ls="--", lw=1.2, label=DEMONSTRATOR)
            ax.fill_between(xs, m - s, m + s, color="0.6", alpha=0.2, lw=0)
            handles[DEMONSTRATOR] = line
        for label in labels:
            lg = g[g["label"] == label].sort_values(x)
            if lg.empty:
                continue
            xs, m = lg[x].to_numpy(float), lg["mean"].to_numpy(float)
            s = lg["std"].to_numpy(float)
            ref = (lg["kind"] != "imitation").any()
            (line,) = ax.plot(xs, m, color=colors[label], marker="o", ms=3.5, lw=1.5,
                              ls=":" if ref else "-", label=label)
            ax.fill_between(xs, m - s, m + s, color=colors[label], alpha=0.2, lw=0)
            handles[label] = line
        if x == "n_pairs":
            from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

            ax.set_xscale("log")
            ax.xaxis.set_major_locator(FixedLocator(sorted(set(g[x].astype(float)))))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{int(round(v)):,}"))
            ax.xaxis.set_minor_locator(NullLocator())
        ax.set_title(_panel_title(x, key), fontsize=9)
        ax.set_xlabel("eps (probability of a non-optimal action)" if x == "eps"
                      else "state-action pairs N")
        ax.set_ylabel("normalised score")
    fig.legend(list(handles.values()), list(handles), loc="outside lower center",
               ncol=min(len(handles), 5), frameon=False, fontsize=8)
    name = "score_vs_eps" if x == "eps" else "score_vs_pairs"
    title = ("Normalised score vs. eps" if x == "eps"
             else "Normalised score vs. number of state-action pairs")
    return save(fig, out_dir, f"{suite}_{name}", f"{title} ({suite})")


def bar_figure(agg: pd.DataFrame, suite: str, out_dir: Path) -> FigureFile | None:
    """Grouped bars: tasks x labels with ±std error bars and paper values (black markers)."""
    import seaborn as sns
    from matplotlib.figure import Figure

    sub = agg[agg["suite"] == suite]
    if sub.empty:
        return None
    varying = [c for c in ("noise", "eps", "n_pairs") if sub[c].nunique(dropna=False) > 1]
    tasks = paper.task_order(set(sub["task"]), suite)
    groups: list[tuple[str, pd.DataFrame]] = []
    for task in tasks:
        tg = sub[sub["task"] == task]
        if varying:
            for key, g in tg.groupby(varying, dropna=False, sort=True):
                key = key if isinstance(key, tuple) else (key,)
                extra = ", ".join(f"{c}={fmt_setting(c, v)}" for c, v in zip(varying, key,
                                                                               strict=True))
                groups.append((f"{task}\n{extra}", g))
        else:
            groups.append((task, tg))
    labels = paper.label_order(set(sub["label"]), suite)
    colors = palette(labels)
    width = 0.8 / len(labels)
    with sns.axes_style("whitegrid"), sns.plotting_context("paper"):
        per_group = max(1.6, 0.6 + 0.3 * len(labels))
        fig = Figure(figsize=(2.5 + per_group * len(groups), 3.8), layout="constrained")
        ax = fig.subplots()
    marked = False
    for j, label in enumerate(labels):
        for i, (_, g) in enumerate(groups):
            row = g[g["label"] == label]
            if row.empty:
                continue
            r = row.iloc[0]
            pos = i - 0.4 + width * (j + 0.5)
            ref = r["kind"] != "imitation"
            ax.bar(pos, r["mean"], width * 0.95, yerr=r["std"], color=colors[label],
                   hatch="//" if ref else None, capsize=2,
                   label=label if i == next(k for k, (_, gg) in enumerate(groups)
                                            if (gg["label"] == label).any()) else None)
            if not math.isnan(r["paper_mean"]):
                ax.plot(pos, r["paper_mean"], marker="_", color="black", ms=10, mew=2,
                        label=None if marked else "paper")
                marked = True
    ax.set_xticks(range(len(groups)), [name for name, _ in groups], fontsize=8)
    ax.set_ylabel("normalised score")
    ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
    handles, names = ax.get_legend_handles_labels()
    order = sorted(range(len(names)), key=lambda i: names[i] == "paper")
    ax.legend([handles[i] for i in order], [names[i] for i in order], fontsize=7,
              ncol=1 if len(names) < 8 else 2, frameon=False, loc="upper left",
              bbox_to_anchor=(1.0, 1.0))
    return save(fig, out_dir, f"{suite}_bars", f"Normalised score per task and method ({suite})")


#: line styles of the information groups in a profile figure, least informative first
_GROUP_STYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 1)), (0, (8, 2)))
#: more legend entries than this go beside the axes rather than over the curves
_LEGEND_INSIDE = 6


def profile_figure(profiles: dict[str, tuple[np.ndarray, np.ndarray]], taus: np.ndarray,
                   suite: str, out_dir: Path, groups: dict[str, str] | None = None
                   ) -> FigureFile | None:
    """Performance profiles: the fraction of runs scoring above tau, with 95% CI bands.

    Every label of ``profiles`` gets a line.  When ``groups`` ({label: information group})
    spans several groups, the legend names each label's group and the line style tells the
    groups apart (labels grouped, :func:`reports.tables.order_labels`).  More than
    :data:`_LEGEND_INSIDE` labels put the legend beside the axes.
    """
    if len(profiles) < 2:
        return None
    groups = {k: v for k, v in (groups or {}).items() if k in profiles}
    grouped = mixed(groups)
    labels = order_labels(set(profiles), groups, suite)
    outside = len(labels) > _LEGEND_INSIDE
    fig, (ax,) = panel_grid(1, width=7.4 if outside else 5.2, height=3.4)
    colors = palette(labels)
    for label in labels:
        frac, ci = profiles[label]
        style = (_GROUP_STYLES[max(group_rank(groups[label]), 0) % len(_GROUP_STYLES)]
                 if grouped else "-")
        name = f"{label} {group_heading(groups[label])}" if grouped else label
        ax.plot(taus, frac, color=colors[label], label=name, lw=1.6, ls=style)
        ax.fill_between(taus, ci[0], ci[1], color=colors[label], alpha=0.15, lw=0)
    ax.set_xlabel("normalised score tau")
    ax.set_ylabel("fraction of runs with score > tau")
    ax.set_ylim(0, 1.02)
    if outside:
        fig.legend(*ax.get_legend_handles_labels(), fontsize=7, frameon=False,
                   loc="outside right upper")
    else:
        ax.legend(fontsize=7, frameon=False, loc="upper right")
    return save(fig, out_dir, f"{suite}_profiles",
                 f"Performance profiles over every run and problem ({suite})")


def draw_figures(agg: pd.DataFrame, suite: str, out_dir: Path,
                 profiles: tuple[dict, np.ndarray] | None = None) -> list[FigureFile]:
    """Every figure kind that ``suite``'s aggregated results have the axes for
    (``profiles``: :func:`reports.aggregate.performance_profiles` output and its taus)."""
    out = [f for f in (curve_figure(agg, suite, "eps", out_dir),
                       curve_figure(agg, suite, "n_pairs", out_dir)) if f]
    if suite == "table2" or not out:
        bars = bar_figure(agg, suite, out_dir)
        if bars:
            out.append(bars)
    if profiles is not None:
        prof = profile_figure(profiles[0], profiles[1], suite, out_dir,
                              label_groups(agg[agg["suite"] == suite]))
        if prof:
            out.append(prof)
    return out
