"""summary.json of a sweep: success rates with 95 % intervals, error statistics, failures.

    format        "srb_jump_sweep_summary/1"
    n_cases, n_done, complete, interrupted
    overall       {n, successes, rate, ci95 [lo, hi], plan_failures, sim_errors}
    errors        over the simulated cases: apex_error_rel [-], landing_error [m],
                  max_abs_pitch [rad], each {n, mean, median, p95, min, max}, plus
                  apex_error_rel_abs (the same for |apex error|)
    reasons       failed criterion -> number of cases ("fell", "not settled", "apex",
                  "landing", "plan infeasible", "plan solver_failed", "simulation error", ...)
    grid_axes     the request fields that take more than one value
    cells         per grid cell: the request, n, successes, rate, ci95, median |apex error|
                  [-], median and max landing error [m], max |pitch| [rad], reasons
    failures      per failed case: case_id, label, failure, reproduce (the command)
    engine, timing  where it ran and how fast: startup_s, wall_s (this run's dispatch to its
                  last row), cases_this_run, cases_per_s

The interval is Wilson's score interval (z = 1.96): unlike the normal approximation it stays
inside [0, 1] and is sensible for 0 or n successes, the usual case for a good cell.
"""

import math

import numpy as np

FORMAT = "srb_jump_sweep_summary/1"
Z95 = 1.959963984540054


def wilson(successes, n, z=Z95):
    """Wilson score interval [lo, hi] of a binomial proportion (None for n = 0)."""
    if n <= 0:
        return None
    p = successes / n
    denom = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    # The ends are exact at 0 and n successes (round-off would leave 1 - 1e-16).
    lo = 0.0 if successes == 0 else max(0.0, center - half)
    hi = 1.0 if successes == n else min(1.0, center + half)
    return [lo, hi]


def stats(values):
    """{n, mean, median, p95, min, max} of the finite values (n = 0 and None otherwise)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": None, "median": None, "p95": None, "min": None, "max": None}
    return {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)), "min": float(v.min()), "max": float(v.max())}


def reasons(row):
    """Short codes of every criterion a case failed."""
    if row.get("success"):
        return []
    if row.get("plan_status") != "ok":
        return [f"plan {row.get('plan_status')}"]
    if row.get("sim_status") != "ok":
        return ["simulation error"]
    out = []
    for text in row.get("failed") or []:
        for prefix, code in (("fell", "fell"), ("not settled", "not settled"),
                             ("apex", "apex"), ("touchdown", "landing"),
                             ("no touchdown", "landing")):
            if text.startswith(prefix):
                out.append(code)
                break
        else:
            out.append(text.split(":")[0][:40])
    return out or ["no success"]


def _count(rows):
    counts = {}
    for row in rows:
        for code in reasons(row):
            counts[code] = counts.get(code, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def _rate(rows):
    n = len(rows)
    k = sum(1 for r in rows if r.get("success"))
    return {"n": n, "successes": k, "rate": k / n if n else None, "ci95": wilson(k, n)}


def _simulated(rows):
    return [r for r in rows if r.get("sim_status") == "ok"]


def summarize(rows, definition, n_cases, interrupted=False, engine=None, timing=None):
    """The summary dict of `rows` (the finished rows of a sweep of `n_cases` cases)."""
    from srb_jump_apps.sweep.cases import AXES

    sim = _simulated(rows)
    apex = [r.get("apex_error_rel") for r in sim]
    overall = _rate(rows)
    overall["plan_failures"] = sum(1 for r in rows if r.get("plan_status") != "ok")
    overall["sim_errors"] = sum(1 for r in rows if r.get("plan_status") == "ok"
                                and r.get("sim_status") != "ok")
    cells = {}
    for row in rows:
        cells.setdefault(row["cell"], []).append(row)
    cell_out = []
    for cell, group in sorted(cells.items()):
        gsim = _simulated(group)
        entry = {"cell": cell, **{k: group[0][k] for k in AXES}, **_rate(group)}
        entry.update(
            apex_error_rel_abs_median=stats([abs(r["apex_error_rel"]) for r in gsim
                                             if r.get("apex_error_rel") is not None])["median"],
            landing_error_median=stats([r.get("landing_error") for r in gsim])["median"],
            landing_error_max=stats([r.get("landing_error") for r in gsim])["max"],
            max_abs_pitch_max=stats([r.get("max_abs_pitch") for r in gsim])["max"],
            reasons=_count(group))
        cell_out.append(entry)
    failures = [{"case_id": r["case_id"], "label": row_label(r), "failure": r.get("failure", ""),
                 "reproduce": r.get("reproduce", "")}
                for r in sorted(rows, key=lambda r: r["index"]) if not r.get("success")]
    return {
        "format": FORMAT, "robot": definition.robot, "definition": definition.to_dict(),
        "n_cases": int(n_cases), "n_done": len(rows),
        "complete": len(rows) == n_cases and not interrupted, "interrupted": bool(interrupted),
        "overall": overall,
        "errors": {"apex_error_rel": stats(apex),
                   "apex_error_rel_abs": stats([abs(a) for a in apex if a is not None]),
                   "landing_error": stats([r.get("landing_error") for r in sim]),
                   "max_abs_pitch": stats([r.get("max_abs_pitch") for r in sim])},
        "reasons": _count(rows), "grid_axes": definition.grid_axes, "cells": cell_out,
        "failures": failures, "engine": engine or {}, "timing": timing or {}}


def row_label(row):
    """Short human text of a row's case: 'h 0.100 fwd +0.200 stand 0.180 | mass=...'."""
    parts = [f"h {row['height']:.3f}"]
    for key, name in (("forward", "fwd"), ("lateral", "lat"), ("yaw", "yaw")):
        if row.get(key):
            parts.append(f"{name} {row[key]:+.3f}")
    parts.append(f"stand {row['stand_height']:.3f}")
    text = " ".join(parts)
    return text + (f" | {row['perturb_text']}" if row.get("perturb_text") else "")


def text_lines(summary):
    """A few lines for the terminal."""
    o = summary["overall"]
    ci = o["ci95"] or [float("nan"), float("nan")]
    e = summary["errors"]
    lines = [f"success {o['successes']}/{o['n']} ({100 * (o['rate'] or 0):.1f} %, 95 % CI "
             f"{100 * ci[0]:.1f}-{100 * ci[1]:.1f} %); plan failures {o['plan_failures']}, "
             f"simulation errors {o['sim_errors']}"]
    a, land, p = e["apex_error_rel_abs"], e["landing_error"], e["max_abs_pitch"]
    if a["n"]:
        lines.append(f"|apex error| median {100 * a['median']:.1f} %, p95 {100 * a['p95']:.1f} "
                     f"%; landing error median {100 * (land['median'] or 0):.1f} cm, max "
                     f"{100 * (land['max'] or 0):.1f} cm; max |pitch| "
                     f"{math.degrees(p['max'] or 0):.1f} deg")
    if summary["reasons"]:
        lines.append("failed criteria: " + ", ".join(f"{k} {v}"
                                                      for k, v in summary["reasons"].items()))
    return lines
