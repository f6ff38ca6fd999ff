"""The report of a sweep: ``summary.md`` and ``plots/<metric>.png``, pure functions of results.parquet.

- ``summary.md``: per controller, median, 5th and 95th percentile of the chosen metrics over its complete
  cases and its failure count, a table per grid point with grid axes, and the failed cases.
- ``plots/<metric>.png``: box plots over the draws per controller (grouped by grid point), the metric
  against each grid axis per controller (median, with a 5-95 % band over the draws and the other axes),
  and against each Monte Carlo axis (a point per case). Both are pure functions of results.parquet
  (:func:`write_report`).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from hydrosim.core.distributions import DISTRIBUTIONS, Distribution
from hydrosim.studies.sweep.results import RESULTS, read_results, write_text_whole
from hydrosim.studies.sweep.spec import DEFAULT_METRICS


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _stats(values: list) -> tuple[float, float, float, int] | None:
    x = np.array([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return None
    p5, med, p95 = np.percentile(x, [5, 50, 95])
    return float(med), float(p5), float(p95), int(x.size)


def summary_markdown(table: pa.Table, meta: Mapping[str, Any]) -> str:
    """summary.md of a results table."""
    data = table.to_pydict()
    n = table.num_rows
    labels = list(meta.get("labels") or dict.fromkeys(data.get("controller", [])))
    metrics = [m for m in meta.get("metrics", DEFAULT_METRICS) if m in data]
    grid = meta.get("grid", {})
    mc = meta.get("mc", {})
    status = data.get("status", [])
    lines = [f"# Sweep {meta.get('name', '')}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    complete = sum(s == "complete" for s in status)
    lines.append(f"Base scenario `{meta.get('scenario')}` ({meta.get('scenario_file')}), joint `{meta.get('joint')}`; "
                 f"{n} of {meta.get('n_cases', n)} cases in results.parquet, {complete} complete, "
                 f"{n - complete} not.")
    lines.append("")
    if meta.get("overrides"):
        lines.append("Overrides: " + ", ".join(f"`{k} = {v}`" for k, v in meta["overrides"].items()) + ".")
    for key, values in grid.items():
        lines.append(f"Grid `{key}`: {', '.join(_fmt(v) for v in values)}.")
    for key, d in mc.items():
        dist = Distribution(d["dist"], *[d[p] for p in DISTRIBUTIONS[d["dist"]]])
        lines.append(f"Monte Carlo `{key}`: {dist.describe()}.")
    if meta.get("samples"):
        lines.append(f"{meta['samples']} draws, seed {meta.get('seed')}"
                     + (", a scenario seed per draw" if meta.get("reseed") else "") + ".")
    lines.append("")
    lines.append("Statistics over each controller's complete cases: median, 5th and 95th percentile (linear "
                 "interpolation), n the number of cases with a value.")
    for label in labels:
        idx = [i for i in range(n) if data["controller"][i] == label]
        ok = [i for i in idx if status[i] == "complete"]
        fails: dict[str, int] = {}
        for i in idx:
            if status[i] != "complete":
                fails[status[i]] = fails.get(status[i], 0) + 1
        lines += ["", f"## {label}", ""]
        detail = f" ({', '.join(f'{k} {v}' for k, v in fails.items())})" if fails else ""
        lines.append(f"{len(idx)} cases, {len(ok)} complete, failures: {sum(fails.values())}{detail}.")
        lines += ["", "| metric | median | p5 | p95 | n |", "|---|---|---|---|---|"]
        for m in metrics:
            st = _stats([data[m][i] for i in ok])
            lines.append(f"| {m} | " + (" | ".join(_fmt(v) for v in st) if st else "- | - | - | 0") + " |")
        if grid and ok:
            keys = list(grid)
            lines += ["", "By grid point" + (" (median [p5, p95] over the draws):" if meta.get("samples") else ":"), ""]
            lines.append("| " + " | ".join(f"`{k}`" for k in keys) + " | " + " | ".join(metrics) + " | failures |")
            lines.append("|" + "---|" * (len(keys) + len(metrics) + 1))
            points = sorted({data["grid_point"][i] for i in idx})
            for g in points:
                gi = [i for i in idx if data["grid_point"][i] == g]
                gok = [i for i in gi if status[i] == "complete"]
                cells = [_fmt(data[k][gi[0]]) for k in keys]
                for m in metrics:
                    st = _stats([data[m][i] for i in gok])
                    if st is None:
                        cells.append("-")
                    elif st[3] > 1:
                        cells.append(f"{_fmt(st[0])} [{_fmt(st[1])}, {_fmt(st[2])}]")
                    else:
                        cells.append(_fmt(st[0]))
                cells.append(str(len(gi) - len(gok)))
                lines.append("| " + " | ".join(cells) + " |")
    bad = [i for i in range(n) if status[i] != "complete"]
    if bad:
        axes = [*grid, *mc, *(("seed",) if meta.get("reseed") else ())]
        lines += ["", "## Failed cases", ""]
        lines += ["| case | controller | " + " | ".join(f"`{k}`" for k in axes) + " | status | error |",
                  "|" + "---|" * (len(axes) + 4)]
        for i in bad[:50]:
            err = (data["error"][i] or "").replace("|", "\\|").replace("\n", " ")
            lines.append(f"| {data['case'][i]} | {data['controller'][i]} | "
                         + " | ".join(_fmt(data[k][i]) for k in axes) + f" | {status[i]} | {err} |")
        if len(bad) > 50:
            lines.append(f"\n... and {len(bad) - 50} more (results.parquet has them all).")
    plots = [m for m in metrics if _plot_panels(meta, data, m)]
    if plots:
        lines += ["", "## Plots", ""]
        lines += [f"![{m}](plots/{_plot_name(m)})" for m in plots]
    return "\n".join(lines) + "\n"


def _plot_name(metric: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", metric) + ".png"


def _plot_panels(meta, data, metric) -> list[tuple[str, str | None]]:
    if metric not in data or not any(s == "complete" and v is not None
                                     for s, v in zip(data["status"], data[metric], strict=True)):
        return []
    panels: list[tuple[str, str | None]] = []
    if meta.get("mc") or meta.get("samples"):
        panels.append(("box", None))
    panels += [("grid", k) for k in meta.get("grid", {})]
    panels += [("mc", k) for k in meta.get("mc", {})]
    return panels


def write_report(out: str | Path) -> None:
    """summary.md and plots/ from out/results.parquet (atomically each)."""
    out = Path(out)
    table, meta = read_results(out / RESULTS)
    write_text_whole(out / "summary.md", summary_markdown(table, meta))
    plots = out / "plots"
    tmp = Path(tempfile.mkdtemp(prefix=".plots.", suffix=".tmp", dir=out))
    try:
        write_plots(table, meta, tmp)
        tmp.chmod(0o755)
        old = None
        if plots.exists():
            old = out / f".plots.{os.getpid()}.old"
            shutil.rmtree(old, ignore_errors=True)
            os.replace(plots, old)
        os.replace(tmp, plots)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_plots(table: pa.Table, meta: Mapping[str, Any], directory: Path) -> list[Path]:
    """One PNG per chosen metric: box plots over the draws, the metric against each axis, per controller."""
    from matplotlib.figure import Figure

    data = table.to_pydict()
    labels = list(meta.get("labels") or dict.fromkeys(data["controller"]))
    colors = {lab: f"C{i % 10}" for i, lab in enumerate(labels)}
    ok = [i for i in range(table.num_rows) if data["status"][i] == "complete"]
    grid = meta.get("grid", {})
    written = []
    for metric in meta.get("metrics", DEFAULT_METRICS):
        panels = _plot_panels(meta, data, metric)
        if not panels:
            continue
        ncols = min(3, len(panels))
        nrows = math.ceil(len(panels) / ncols)
        height = 3.9 * nrows
        fig = Figure(figsize=(5.0 * ncols, height))
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        width = 5.0 * ncols
        fig.subplots_adjust(left=0.9 / width, right=1 - 0.25 / width, bottom=0.6 / height, top=1 - 0.75 / height,
                            wspace=0.28, hspace=0.4)
        vals = [data[metric][i] for i in ok if data[metric][i] is not None]
        logy = bool(vals) and min(vals) > 0 and max(vals) / min(vals) > 50
        for ax, (kind, key) in zip(axes, panels, strict=False):
            if kind == "box":
                _box_panel(ax, data, ok, metric, labels, colors, grid)
            elif kind == "grid":
                _grid_panel(ax, data, ok, metric, labels, colors, key, grid[key])
            else:
                _mc_panel(ax, data, ok, metric, labels, colors, key, meta["mc"][key])
            ax.set_ylabel(metric)
            if logy:
                ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        fig.suptitle(f"{meta.get('name', '')}: {metric} ({len(ok)} complete cases)")
        path = directory / _plot_name(metric)
        fig.savefig(path, dpi=90)
        written.append(path)
    return written


def _box_panel(ax, data, ok, metric, labels, colors, grid) -> None:
    points = sorted({data["grid_point"][i] for i in ok}) if grid else [None]
    if len(points) * len(labels) > 60:
        points = [None]  # too many boxes: pool the grid points
    positions, boxes, box_colors, ticks, tick_labels = [], [], [], [], []
    pos = 0.0
    for g in points:
        start = pos
        for lab in labels:
            v = [data[metric][i] for i in ok if data["controller"][i] == lab
                 and (g is None or data["grid_point"][i] == g) and data[metric][i] is not None]
            if v:
                positions.append(pos)
                boxes.append(v)
                box_colors.append(colors[lab])
            pos += 1.0
        ticks.append((start + pos - 1.0) / 2)
        if g is None:
            tick_labels.append("all cases" if grid else "")
        else:
            i0 = next(i for i in ok if data["grid_point"][i] == g)
            tick_labels.append("\n".join(f"{k.rsplit('.', 1)[-1]}={_fmt(data[k][i0])}" for k in grid))
        pos += 0.6
    if not boxes:
        return
    bp = ax.boxplot(boxes, positions=positions, widths=0.7, patch_artist=True, whis=(5, 95), showfliers=True,
                    flierprops={"markersize": 3}, medianprops={"color": "black"})
    for patch, c in zip(bp["boxes"], box_colors, strict=True):
        patch.set_facecolor(c)
        patch.set_alpha(0.5)
    ax.set_xticks(ticks, tick_labels, fontsize=8)
    for lab in labels:
        ax.plot([], [], color=colors[lab], lw=6, alpha=0.5, label=lab)
    ax.legend(fontsize=8)
    ax.set_title("over the draws (whiskers 5-95 %)", fontsize=9)


def _grid_panel(ax, data, ok, metric, labels, colors, key, values) -> None:
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    xs = list(values) if numeric else list(range(len(values)))
    band = False
    for lab in labels:
        med, lo, hi, x_ok = [], [], [], []
        for x, v in zip(xs, values, strict=True):
            st = _stats([data[metric][i] for i in ok if data["controller"][i] == lab and data[key][i] == v])
            if st is not None:
                x_ok.append(x)
                med.append(st[0])
                lo.append(st[1])
                hi.append(st[2])
        if not x_ok:
            continue
        ax.plot(x_ok, med, "o--" if lab.endswith("_matched") else "o-", color=colors[lab], label=lab, ms=4)
        if any(h > low for h, low in zip(hi, lo, strict=True)):
            ax.fill_between(x_ok, lo, hi, color=colors[lab], alpha=0.15)
            band = True
    if not numeric:
        ax.set_xticks(xs, [str(v) for v in values])
    ax.set_xlabel(key)
    ax.legend(fontsize=8)
    ax.set_title("median, 5-95 % band" if band else "a point per case", fontsize=9)


def _mc_panel(ax, data, ok, metric, labels, colors, key, dist) -> None:
    for lab in labels:
        pts = [(data[key][i], data[metric][i]) for i in ok if data["controller"][i] == lab
               and data[metric][i] is not None]
        if pts:
            x, y = zip(*pts, strict=True)
            ax.scatter(x, y, s=10, color=colors[lab], alpha=0.6, label=lab, linewidths=0)
    if dist.get("dist") == "loguniform":
        ax.set_xscale("log")
    ax.set_xlabel(key)
    ax.legend(fontsize=8, markerscale=2)
    ax.set_title("a point per case", fontsize=9)


# ---------------------------------------------------------------------------------------------------------
# Command line
