"""Figures of a sweep (PNG, matplotlib's Agg backend).

envelope.png: four heatmaps over two grid axes (x, y): success rate (cells annotated k/n),
median |apex error| [%], median landing error [cm] and largest |pitch| [deg] of the simulated
runs. Cases that differ in the other axes or in their perturbation are pooled into the cell.

robustness.png: histograms of the apex error [%], the landing error [cm] and the largest
|pitch| [deg] over the simulated runs, and the success rate (with its Wilson 95 % interval)
over bins of each perturbation parameter that was sampled.
"""

import math
from pathlib import Path

import numpy as np

from srb_jump_apps.sweep.cases import AXES, AXIS_UNITS
from srb_jump_apps.sweep.summary import wilson

PERTURB_COLUMNS = {"mass": ("perturb_mass", "mass scale [-]"),
                   "friction": ("perturb_friction", "friction [-]"),
                   "tilt": ("perturb_tilt", "initial tilt [rad]"),
                   "noise": ("perturb_noise", "noise scale [-]")}


def default_axes(definition):
    """The two grid axes with the most values (ties: AXES order); fewer if fewer vary."""
    varying = sorted(definition.grid_axes, key=lambda a: (-len(definition.axes[a]),
                                                          list(AXES).index(a)))
    pick = varying[:2]
    # x: the later of the two in AXES order (height is usually y, as in the envelope bench)
    return sorted(pick, key=lambda a: list(AXES).index(a), reverse=True)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path):
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=100)
    tmp.replace(path)


def envelope_grid(rows, definition, axes):
    """Cell arrays over (y, x): n, successes and the three error figures (NaN where empty)."""
    names = list(axes) + [None] * (2 - len(axes))
    x_name, y_name = names[0], names[1]
    xs = list(definition.axes[x_name]) if x_name else [None]
    ys = list(definition.axes[y_name]) if y_name else [None]
    shape = (len(ys), len(xs))
    n = np.zeros(shape, dtype=int)
    k = np.zeros(shape, dtype=int)
    groups = {}
    for row in rows:
        j = xs.index(row[x_name]) if x_name else 0
        i = ys.index(row[y_name]) if y_name else 0
        n[i, j] += 1
        k[i, j] += 1 if row.get("success") else 0
        if row.get("sim_status") == "ok":
            groups.setdefault((i, j), []).append(row)
    apex, land, pitch = (np.full(shape, np.nan) for _ in range(3))
    for (i, j), group in groups.items():
        a = [abs(r["apex_error_rel"]) for r in group if r.get("apex_error_rel") is not None]
        lnd = [r["landing_error"] for r in group if r.get("landing_error") is not None]
        p = [r["max_abs_pitch"] for r in group if r.get("max_abs_pitch") is not None]
        apex[i, j] = 100 * np.median(a) if a else np.nan
        land[i, j] = 100 * np.median(lnd) if lnd else np.nan
        pitch[i, j] = math.degrees(max(p)) if p else np.nan
    return {"x": x_name, "y": y_name, "xs": xs, "ys": ys, "n": n, "k": k,
            "apex": apex, "landing": land, "pitch": pitch}


def write_envelope(rows, definition, path, axes=None):
    """The four envelope heatmaps; returns the path (None when no axis varies)."""
    axes = list(axes) if axes else default_axes(definition)
    if not axes or not rows:
        return None
    g = envelope_grid(rows, definition, axes)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(g["n"] > 0, g["k"] / np.maximum(g["n"], 1), np.nan)
    plt = _plt()
    # Fixed colour ranges (a value beyond saturates; the annotation gives it), so that one
    # figure reads like the next: 20 % apex, 5 cm landing, 20 deg pitch are all "bad".
    panels = (("success rate", rate, "RdYlGn", (0.0, 1.0), None),
              ("median |apex error| [%]", g["apex"], "YlOrRd", (0.0, 20.0), "{:.1f}"),
              ("median landing error [cm]", g["landing"], "YlOrRd", (0.0, 5.0), "{:.1f}"),
              ("max |pitch| [deg]", g["pitch"], "YlOrRd", (0.0, 20.0), "{:.1f}"))
    fig, axs = plt.subplots(1, 4, figsize=(4.3 * 4, 0.9 * len(g["ys"]) + 3.2))
    for ax, (title, data, cmap, (lo, hi), fmt) in zip(axs, panels):
        ax.imshow(np.ma.masked_invalid(data), origin="lower", cmap=cmap, vmin=lo, vmax=hi,
                  aspect="auto")
        for i in range(len(g["ys"])):
            for j in range(len(g["xs"])):
                if fmt is None:
                    text = f"{g['k'][i, j]}/{g['n'][i, j]}" if g["n"][i, j] else "-"
                else:
                    v = data[i, j]
                    text = "-" if not np.isfinite(v) else fmt.format(v)
                ax.text(j, i, text, ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(g["xs"])), [_tick(v) for v in g["xs"]])
        ax.set_yticks(range(len(g["ys"])), [_tick(v) for v in g["ys"]])
        ax.set_xlabel(_axis_label(g["x"]))
        ax.set_ylabel(_axis_label(g["y"]))
        ax.set_title(title)
    pooled = [a for a in definition.grid_axes if a not in axes]
    note = f"; pooled over {', '.join(pooled)}" if pooled else ""
    samples = f", {definition.samples} perturbed runs per cell" if definition.samples else ""
    fig.suptitle(f"Jump envelope of {Path(str(definition.robot)).stem}{samples}{note}")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return Path(path)


def write_robustness(rows, definition, path):
    """Error histograms and success rate per perturbation bin; None with < 2 simulated runs."""
    sim = [r for r in rows if r.get("sim_status") == "ok"]
    if len(sim) < 2:
        return None
    keys = [k for k in PERTURB_COLUMNS if k in definition.ranges
            and definition.ranges[k][0] < definition.ranges[k][1]]
    cols = max(3, len(keys))
    plt = _plt()
    fig, axs = plt.subplots(2 if keys else 1, cols, figsize=(4.2 * cols, 7.0 if keys else 3.6),
                            squeeze=False)
    def pairs(field, scale):
        return [(scale(r[field]), bool(r.get("success"))) for r in sim
                if r.get(field) is not None]

    hist = (("apex error [%]", pairs("apex_error_rel", lambda v: 100 * v)),
            ("landing error [cm]", pairs("landing_error", lambda v: 100 * v)),
            ("max |pitch| [deg]", pairs("max_abs_pitch", math.degrees)))
    for ax, (title, data) in zip(axs[0], hist):
        values = [v for v, _ in data]
        ok = [v for v, good in data if good]
        bins = min(30, max(5, len(values) // 5))
        ax.hist(values, bins=bins, color="#9ab", label="all")
        if ok and len(ok) < len(values):
            ax.hist(ok, bins=bins, color="#4a8", alpha=0.7, label="succeeded")
            ax.legend(fontsize=8)
        ax.set_xlabel(title)
        ax.set_ylabel("runs")
    for ax in axs[0][len(hist):]:
        ax.axis("off")
    for ax, key in zip(axs[1] if keys else [], keys):
        column, label = PERTURB_COLUMNS[key]
        values = np.array([r[column] for r in rows], dtype=float)
        success = np.array([bool(r.get("success")) for r in rows])
        edges = np.linspace(*definition.ranges[key], 7)
        mids, rates, lo, hi = [], [], [], []
        for b in range(len(edges) - 1):
            inside = (values >= edges[b]) & ((values < edges[b + 1]) if b < len(edges) - 2
                                             else (values <= edges[b + 1]))
            n = int(inside.sum())
            if n:
                k = int(success[inside].sum())
                ci = wilson(k, n)
                mids.append(0.5 * (edges[b] + edges[b + 1]))
                rates.append(k / n)
                lo.append(k / n - ci[0])
                hi.append(ci[1] - k / n)
        ax.errorbar(mids, rates, yerr=[lo, hi], fmt="o-", capsize=3)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(label)
        ax.set_ylabel("success rate (95 % CI)")
    if keys:
        for ax in axs[1][len(keys):]:
            ax.axis("off")
    good = sum(1 for r in rows if r.get("success"))
    fig.suptitle(f"Robustness: {len(sim)} simulated runs, {good} of {len(rows)} cases "
                 "succeeded")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return Path(path)


def _tick(value):
    return "-" if value is None else f"{value:g}"


def _axis_label(name):
    if name is None:
        return ""
    return f"{name.replace('_', ' ')} [{AXIS_UNITS[name]}]"
