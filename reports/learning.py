"""Learning curves from the records: score against budget, and whether a run was still rising.

Every record made since curves were kept holds its method's score at regular points of its
budget (``ResultRecord.curve``, :mod:`bench.harness.curves`): env steps for the interaction
methods, iterations for BCND. A point scores only a few of the cell's evaluation episodes, so a
curve is a coarse, noisy view; the record's own score (all episodes) stays the number.

Verdict per setting and method ("still improving when the budget ended"): the mean over seeds of
each seed's rise over the last fifth of its budget (its score at the end minus its score at 80%,
interpolated between points) is compared with the spread over seeds of the final scores (the
population std, as the tables use) and with :data:`FLAT`: a rise larger than both says the
budget, not the method, set the number.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from bench.harness.records import ResultRecord
from reports import paper
from reports.aggregate import setting_of
from reports.readings import AS_STORED, Readings
from reports.tables import Table, fmt_mean_std, fmt_num, fmt_setting

#: where the last fifth of a budget starts
LAST_FIFTH = 0.8
#: a rise below this (a hundredth of the expert's normalised score) counts as flat, whatever
#: the seeds' spread (one seed has none)
FLAT = 0.01
SETTING = ["suite", "task", "noise", "eps", "n_pairs", "label"]


def curves_frame(records: Iterable[ResultRecord], acting: str = "profile",
                 readings: Readings = AS_STORED) -> pd.DataFrame:
    """One row per curve point of every ``ok`` record that has a curve.

    Columns: the setting keys, ``seed``, ``unit`` (env_steps / iterations), ``done``,
    ``fraction`` (of the budget) and ``score`` (mean normalised return of the point's
    episodes under the protocol ``acting`` names, as in :func:`reports.aggregate.records_frame`).
    """
    rows = []
    for r in records:
        points = (r.curve or {}).get("points") or []
        if r.status != "ok" or not points:
            continue
        used = readings.protocol(r, acting)
        for p in points:
            values = p.get(used) or []
            rows.append({"cell_id": r.cell_id, "suite": r.suite, "task": r.task,
                         **setting_of(r),
                         "n_pairs": int(r.n_pairs), "label": r.label, "seed": int(r.seed),
                         "unit": p["unit"], "done": int(p["done"]), "total": int(p["total"]),
                         "fraction": float(p["fraction"]), "acting": used,
                         "score": float(np.mean(values)) if values else float("nan")})
    return pd.DataFrame(rows, columns=["cell_id", *SETTING, "seed", "unit", "done", "total",
                                       "fraction", "acting", "score"])


def _at(curve: pd.DataFrame, fraction: float) -> float:
    """The curve's score at ``fraction`` of its budget, linear between points (NaN before
    its first point)."""
    curve = curve.sort_values("fraction")
    x, y = curve["fraction"].to_numpy(), curve["score"].to_numpy()
    if len(x) == 0 or fraction < x[0] - 1e-9:
        return float("nan")
    return float(np.interp(fraction, x, y))


def verdicts(frame: pd.DataFrame) -> pd.DataFrame:
    """Per setting: seeds, points per curve, final mean and std, rise over the last fifth
    (mean over seeds), and ``still_improving`` (rise > the seeds' spread of final scores)."""
    rows = []
    for key, g in frame.groupby(SETTING, dropna=False, sort=False):
        finals, rises = [], []
        for _, curve in g.groupby("seed"):
            finals.append(_at(curve, 1.0))
            rises.append(_at(curve, 1.0) - _at(curve, LAST_FIFTH))
        finals_a, rises_a = np.array(finals), np.array(rises)
        rise = float(np.nanmean(rises_a)) if np.isfinite(rises_a).any() else float("nan")
        spread = float(np.std(finals_a)) if len(finals_a) > 1 else 0.0
        rows.append({**dict(zip(SETTING, key)), "seeds": len(finals),
                     "points": int(g.groupby("seed").size().max()),
                     "unit": g["unit"].iloc[0], "total": int(g["total"].max()),
                     "final_mean": float(np.mean(finals_a)), "final_std": spread,
                     "rise_last_fifth": rise,
                     "still_improving": bool(np.isfinite(rise) and rise > max(spread, FLAT))})
    return pd.DataFrame(rows)


def curve_table(frame: pd.DataFrame, suite: str) -> Table | None:
    """The verdict table of one suite (None when none of its records has a curve)."""
    v = verdicts(frame[frame["suite"] == suite]) if len(frame) else pd.DataFrame()
    if v.empty:
        return None
    out = pd.DataFrame({
        "task": v["task"], "setting": [f"{n} eps={fmt_setting('eps', e)} N={p}"
                                       for n, e, p in zip(v["noise"], v["eps"], v["n_pairs"])],
        "method": v["label"], "seeds": v["seeds"].astype(str),
        "budget": [f"{t:,} {u.replace('_', ' ')}" for t, u in zip(v["total"], v["unit"])],
        "points": v["points"].astype(str),
        "curve end (few episodes)": [fmt_mean_std(m, s) for m, s in
                                     zip(v["final_mean"], v["final_std"])],
        "rise over last fifth": [fmt_num(r) for r in v["rise_last_fifth"]],
        "still improving": ["yes" if s else "no" for s in v["still_improving"]],
    }).set_index(["task", "setting", "method"])
    return Table(f"{suite}: learning curves (still improving when the budget ended?)", out,
                 notes=["each point scores the first few of the cell's evaluation episodes "
                        "(a coarse view; the tables' scores use all episodes)",
                        "still improving: the mean rise over the budget's last fifth is larger "
                        f"than the spread (std) of the seeds' final curve scores and than {FLAT}"])


def curve_figure(frame: pd.DataFrame, suite: str, out_dir: Path):
    """Score against budget per task (panels) and method (lines, mean ± std over seeds), the
    paper's number as a dashed line where it has one; None without curves."""
    from reports.canvas import palette, panel_grid, save

    sub = frame[frame["suite"] == suite]
    if sub.empty:
        return None
    panels = list(sub.groupby(["task", "noise", "eps", "n_pairs"], dropna=False, sort=False))
    fig, axes = panel_grid(len(panels))
    colours = palette(sorted(set(sub["label"])))
    for ax, ((task, noise, eps, n), g) in zip(axes, panels):
        for label, lg in g.groupby("label", sort=False):
            stats = lg.groupby("done")["score"].agg(["mean", "std"]).fillna(0.0)
            ax.plot(stats.index, stats["mean"], marker=".", label=label, color=colours[label])
            ax.fill_between(stats.index, stats["mean"] - stats["std"],
                            stats["mean"] + stats["std"], color=colours[label], alpha=0.15)
            ref = paper.paper_value(suite, label, task)
            if ref is not None:
                ax.axhline(ref[0], ls="--", lw=0.8, color=colours[label])
        unit = g["unit"].iloc[0].replace("_", " ")
        ax.set_title(f"{task} {noise} eps={fmt_setting('eps', eps)} N={n}", fontsize=8)
        ax.set_xlabel(unit)
        ax.set_ylabel("normalised score")
    axes[0].legend(fontsize=6)
    return save(fig, out_dir, f"{suite}_learning_curves",
                 f"{suite}: learning curves (dashed: the paper's number)")
