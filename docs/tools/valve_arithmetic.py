"""Where the valve arithmetic's re-baselining moved bits: docs/valve_arithmetic.json and docs/valve_arithmetic.md.

Issue 23 changed the orifice law's fourth root from ``r ** -0.25`` (``pow``) to two square roots
(``hydrosim.core.hydraulics.physics``; docs/design.md, "The valve arithmetic"). This tool measures what that
moved in every bundled scenario's trace: run ``save`` on the tree before the change and on the tree after it,
then ``compare`` the two files (it writes the JSON and renders the page from it; ``render`` alone re-renders).

    python docs/tools/valve_arithmetic.py save BEFORE.npz      # on the old tree
    python docs/tools/valve_arithmetic.py save AFTER.npz       # on the new tree
    python docs/tools/valve_arithmetic.py compare BEFORE.npz AFTER.npz [OLD.json NEW.json]...
    python docs/tools/valve_arithmetic.py render

Per scenario and column: the largest absolute difference and that difference over the column's largest
magnitude (a relative figure that does not blow up where a column crosses zero), and one md5 of the trace
after the change (tests/test_valve_arithmetic.py re-runs one scenario and checks it against them). Given the
committed reports before and after (pairs of JSON files: the validation report ``docs/validation/report.json``,
the paper's ``docs/report/claims.json``; NEW named relative to the checkout), also every count and verdict in
them that moved.
"""

from __future__ import annotations

import hashlib
import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
JSON = ROOT / "docs" / "valve_arithmetic.json"
PAGE = ROOT / "docs" / "valve_arithmetic.md"
sys.path.insert(0, str(ROOT))


def md5(a: np.ndarray) -> str:
    return hashlib.md5(np.ascontiguousarray(a).tobytes()).hexdigest()


def columns_md5(md5s: dict[str, str]) -> str:
    """One md5 for a scenario's trace: of its columns' md5s, in the columns' sorted order."""
    return hashlib.md5(" ".join(f"{k}={md5s[k]}" for k in sorted(md5s)).encode()).hexdigest()


def traces() -> dict[str, np.ndarray]:
    """Every bundled scenario's trace, as ``{"<scenario>::<column>": array}`` (``t`` is a column too)."""
    import hydrosim
    from hydrosim.bundled import SCENARIO, bundled

    out = {}
    for name, path in bundled(SCENARIO).items():
        tr = hydrosim.run_scenario(hydrosim.load(str(path)), record=False).trace
        out[f"{name}::t"] = np.asarray(tr.t)
        out.update({f"{name}::{k}": np.asarray(v) for k, v in tr.columns.items()})
    return out


def compare(before: dict, after: dict) -> dict:
    """The differences of two :func:`traces` results, per scenario (every scenario listed, changed or not)."""
    if set(before) != set(after):
        raise SystemExit(f"the two files have other columns: {sorted(set(before) ^ set(after))[:5]}")
    scenarios: dict[str, dict] = {}
    for key in sorted(before):
        name, col = key.split("::", 1)
        x, y = np.asarray(before[key]), np.asarray(after[key])
        s = scenarios.setdefault(name, {"columns": 0, "changed": {}, "md5_after": {}, "valves": False})
        s["columns"] += 1
        s["md5_after"][col] = md5(y)
        s["valves"] |= col.endswith("/spool")  # a servo valve acts in it (its spool is logged)
        if x.shape != y.shape:
            raise SystemExit(f"{key}: {x.shape} rows before, {y.shape} after")
        if np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"):
            continue
        if x.dtype.kind not in "fc":
            raise SystemExit(f"{key}: a non-float column changed")
        d = float(np.nanmax(np.abs(x - y)))
        scale = float(np.nanmax(np.abs(x)))
        s["changed"][col] = {"max_abs": float(f"{d:.3g}"), "max_rel": float(f"{d / scale:.3g}")}
    for s in scenarios.values():
        s["md5_after"] = columns_md5(s["md5_after"])
    return {"change": "orifice law: r ** -0.25 -> 1 / sqrt(sqrt(r)) (hydrosim/core/hydraulics/physics.py)",
            "scenarios": scenarios}


def report_moves(old: dict, new: dict, path: str = "") -> list[dict]:
    """Every count (int) or verdict (bool, str) of two validation reports that differs: [{path, before, after}]."""
    if isinstance(old, dict) and isinstance(new, dict):
        return [m for k in sorted(set(old) | set(new)) for m in report_moves(old.get(k), new.get(k), f"{path}/{k}")]
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [m for i, (a, b) in enumerate(zip(old, new, strict=True)) for m in report_moves(a, b, f"{path}[{i}]")]
    if old != new and (isinstance(old, bool | int | str) or isinstance(new, bool | int | str)):
        return [{"path": path, "before": old, "after": new}]
    return []


def largest_float_move(old, new, path: str = "") -> dict | None:
    """The real-valued figure of two reports that moved most relative to its size (``meta``, the wall time, left
    out): {path, before, after} or None."""
    if isinstance(old, dict) and isinstance(new, dict):
        found = [largest_float_move(old[k], new[k], f"{path}/{k}") for k in sorted(set(old) & set(new)) if k != "meta"]
    elif isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        found = [largest_float_move(a, b, f"{path}[{i}]") for i, (a, b) in enumerate(zip(old, new, strict=True))]
    elif isinstance(old, float) and isinstance(new, float) and old != new and old == old and new == new:
        return {"path": path, "before": old, "after": new, "rel": abs(new - old) / max(abs(old), abs(new))}
    else:
        return None
    found = [f for f in found if f is not None]
    return max(found, key=lambda f: f["rel"]) if found else None


def _angles(changed: dict) -> float:
    return max((v["max_abs"] for k, v in changed.items() if k.endswith("/q")), default=0.0)


def render(doc: dict | None = None) -> str:
    doc = doc if doc is not None else json.loads(JSON.read_text())
    sc = doc["scenarios"]
    moved = {k: v for k, v in sc.items() if v["changed"]}
    valves = {k for k, v in sc.items() if v["valves"]}
    who = ("exactly the scenarios in which a servo valve acts (a spool column in the trace; some through the "
           "arm's default actuators)" if valves == set(moved) else
           f"{len(valves & set(moved))} of the {len(valves)} with a servo valve and {len(set(moved) - valves)} others")
    worst = max(((n, c, v) for n, s in moved.items() for c, v in s["changed"].items()), key=lambda r: r[2]["max_rel"])
    lines = [
        "# The valve arithmetic's re-baselining (issue 23)",
        "",
        "Generated by `python docs/tools/valve_arithmetic.py` from `docs/valve_arithmetic.json`; do not edit.",
        "",
        "The orifice law's fourth root, `(dp^2 + p_cr^2) ** -0.25`, is now two square roots "
        "(`hydrosim.core.hydraulics.physics`: `orifice_flow`, `orifice_flow_slope`, `orifice_flow_and_slope`; "
        "the plain and the compiled paths call these same functions). `sqrt` is correctly rounded and `pow` is "
        "not the same operation, so the two forms differ in the last bit of the flow for part of the inputs, "
        "and a run that starts there drifts by rounding. Why and what it buys: docs/design.md, "
        "\"The valve arithmetic\".",
        "",
        f"**{len(moved)} of {len(sc)}** bundled scenarios' traces changed: {who}; the others are "
        f"bit-identical. The largest difference relative to its column's largest magnitude is "
        f"**{worst[2]['max_rel']:.2g}** (`{worst[0]}`, `{worst[1]}`); joint angles moved by at most "
        f"**{max(_angles(s['changed']) for s in moved.values()):.2g} rad**.",
        "",
        "| scenario | columns changed | largest relative difference (column) | its absolute difference | "
        "largest joint-angle difference, rad |",
        "|---|---|---|---|---|",
    ]
    for name, s in moved.items():
        col, v = max(s["changed"].items(), key=lambda kv: kv[1]["max_rel"])
        lines.append(f"| `{name}` | {len(s['changed'])} of {s['columns']} | {v['max_rel']:.2g} (`{col}`) | "
                     f"{v['max_abs']:.2g} | {_angles(s['changed']):.2g} |")
    lines += ["", "Unchanged: " + ", ".join(f"`{n}`" for n, s in sc.items() if not s["changed"]) + ".", ""]
    for name, moves in doc.get("reports", {}).items():
        verdicts = [m for m in moves if isinstance(m["before"], bool | str) or isinstance(m["after"], bool | str)]
        lines += [f"## `{name}`", "", f"{len(moves)} of its counts and verdicts moved, **{len(verdicts)} of them "
                  "verdicts**" + (":" if moves else "."), ""]
        big = doc.get("reports_largest_float", {}).get(name)
        if big:
            lines += [f"The real-valued figure that moved most relative to its size: `{big['path']}`, "
                      f"{big['before']:.4g} -> {big['after']:.4g}.", ""]
        if moves:
            lines += ["| where in the file | before | after |", "|---|---|---|"]
            lines += [f"| `{m['path']}` | {m['before']} | {m['after']} |" for m in moves] + [""]
        if "validation" not in name or not moves:
            continue
        lines += ["Why a count moves: a count of samples out of tolerance changes when a sample's error "
                  "crosses the tolerance. These are the `chamber_void` experiment's: its chambers keep their "
                  "deficit while cavitating, the servo hunts around the set point, and that grows the last-bit "
                  "difference of the flows far beyond the bundled runs' drift late in the run, so samples that lay "
                  "a fraction of a per cent of the tolerance from it cross it (both ways: the relief valve's "
                  "count is net one less). The report's real-valued figures mostly move in their trailing digits (a "
                  "few of those the page shows to 3 digits by one unit in the last); a worst error's time can "
                  "jump where two samples are nearly tied for the worst (the figure above). The main cases' "
                  "counts and every verdict are unchanged.", ""]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    warnings.simplefilter("ignore")
    if argv[:1] == ["save"] and len(argv) == 2:
        np.savez(argv[1], **traces())
    elif argv[:1] == ["compare"] and len(argv) >= 3 and len(argv) % 2 == 1:
        doc = compare(dict(np.load(argv[1])), dict(np.load(argv[2])))
        doc["reports"] = {str(Path(new).resolve().relative_to(ROOT)): report_moves(json.loads(Path(old).read_text()),
                                                                                   json.loads(Path(new).read_text()))
                          for old, new in zip(argv[3::2], argv[4::2], strict=True)}
        doc["reports_largest_float"] = {
            str(Path(new).resolve().relative_to(ROOT)): largest_float_move(json.loads(Path(old).read_text()),
                                                                          json.loads(Path(new).read_text()))
            for old, new in zip(argv[3::2], argv[4::2], strict=True)}
        JSON.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        PAGE.write_text(render())  # from the file as written (its keys sorted)
    elif argv == ["render"]:
        PAGE.write_text(render())
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
