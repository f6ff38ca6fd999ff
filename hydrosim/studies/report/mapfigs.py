"""The verdict-map figures: one PNG per claim (``map_<claim>.png``), a cell per grid point coloured by its
verdict and labelled with its margin to flipping; and the figures of the printed forms and the stress search.
Everything drawn comes from the map entries of claims.json (:mod:`~hydrosim.studies.report.maps`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

COLORS = {"holds": "#4caf50", "holds_only_unmatched": "#ffb74d", "does_not_hold": "#e57373",
          "not_testable": "#bdbdbd", "failed": "#616161", "outside_domain": "#ffffff"}
ORDER = tuple(COLORS)


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def map_figure(path: Path, cid: str, entry: Mapping) -> None:
    """Rows: the combinations of every axis but the first; columns: the first axis's values."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    cells: Sequence[Mapping] = entry["cells"]
    axes = list(cells[0]["point"])
    xa, rest = axes[0], axes[1:]
    xs = list(entry["grid"][xa])
    rows = sorted({tuple(c["point"][a] for a in rest) for c in cells}, key=str)
    grid = np.full((len(rows), len(xs)), np.nan)
    text = [["" for _ in xs] for _ in rows]
    for c in cells:
        i = rows.index(tuple(c["point"][a] for a in rest))
        j = xs.index(c["point"][xa])
        grid[i, j] = ORDER.index(c["verdict"]) if c["verdict"] in ORDER else ORDER.index("failed")
        m = c.get("margin")
        if c["verdict"] == "outside_domain":
            text[i][j] = "out"
        elif c["verdict"] == "not_testable":
            text[i][j] = "n/t"
        else:
            text[i][j] = "" if m is None or not math.isfinite(m) else f"{m:+.2g}"
    fig = Figure(figsize=(min(max(8.0, 4.0 + 0.9 * len(xs)), 14), min(max(2.8, 1.6 + 0.32 * len(rows)), 40)), dpi=90,
                 layout="constrained")
    ax = fig.subplots()
    ax.imshow(grid, cmap=ListedColormap(list(COLORS.values())), vmin=-0.5, vmax=len(ORDER) - 0.5, aspect="auto")
    from matplotlib.patches import Rectangle

    for c in cells:
        if c["verdict"] == "outside_domain":  # hatched: outside the claim's domain, not in the shares
            i, j = rows.index(tuple(c["point"][a] for a in rest)), xs.index(c["point"][xa])
            ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", ec="0.55", lw=0))
    for i in range(len(rows)):
        for j in range(len(xs)):
            ax.text(j, i, text[i][j], ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
    ax.set_xlabel(xa)
    ax.set_yticks(range(len(rows)), [", ".join(f"{a}={_fmt(v)}" for a, v in zip(rest, r, strict=True))
                                     for r in rows], fontsize=7)
    hp = entry.get("headline_point", {})
    if hp and xa in hp:
        hr = tuple(hp.get(a) for a in rest)
        if hr in rows and hp[xa] in xs:
            ax.add_patch(Rectangle((xs.index(hp[xa]) - 0.5, rows.index(hr) - 0.5), 1, 1, fill=False, lw=2.5,
                                   ec="black"))
    unit = entry.get("margin_unit", "")
    ax.set_title(f"{cid}: verdict per grid point (box: headline point)\ncell text: margin to flipping, {unit}; "
                 "out: outside the domain; n/t: not testable", fontsize=8, loc="left")
    present = [v for v in ORDER if v in entry.get("shares", {})]
    handles = [Patch(color=COLORS[v], label=f"{v} ({100 * entry['shares'][v]:.0f}% of judged)") for v in present]
    if entry.get("excluded"):
        handles.append(Patch(facecolor="white", edgecolor="0.55", hatch="///",
                             label=f"outside the domain ({entry['excluded']} cells, not in the shares)"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.savefig(path)


def outcome_figure(path: Path, title: str, rows: Sequence[Mapping], key: str) -> None:
    """Bars of each law's RMS error after the transient (log scale), a group per case."""
    from matplotlib.figure import Figure

    labels = ["smcspo", "pdsmcspo", "smcspo_matched"]
    names = ["/".join(_fmt(v) for v in r["point"].values()) for r in rows]
    fig = Figure(figsize=(max(6, 0.9 * len(rows) + 2), 4.2), dpi=90, layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(rows))
    for k, lab in enumerate(labels):
        vals = [(r["metrics"] or {}).get(f"{lab}.after.rms_e", math.nan) if r["metrics"] else math.nan for r in rows]
        ax.bar(x + (k - 1) * 0.27, vals, 0.27, label=lab, color=("tab:red", "tab:blue", "0.3")[k])
    ax.set_yscale("log")
    ax.set_xticks(x, names, rotation=35, ha="right", fontsize=7)
    ax.set_ylabel("RMS e, t >= T/2 (rad)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path)
