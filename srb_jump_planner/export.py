"""Plan writers besides JSON: CSV (one row per knot), a C header, and a PNG figure.

CSV columns: knot, t, phase, x y z, roll pitch yaw, vx vy vz, wx wy wz, ax ay az,
wdx wdy wdz, then per contact <name>_contact, <name>_fx/_fy/_fz, <name>_foot_x/_y/_z.
Row 0 is the given initial state: its knot-only fields (acceleration, forces, contact,
phase) are empty.

C header: sizes as macros (<PREFIX>_N_KNOTS, <PREFIX>_N_CONTACTS, <PREFIX>_DT, ...) and
`static const` arrays with the same names and shapes as the JSON keys, so simulator or
firmware code can include the plan instead of copying numbers by hand. A library header
(`c_library_header_text`, written by `srb-jump library`) holds several plans of one robot with
the entry as the arrays' first index, and lookups by (height, forward, yaw).

OutputSet: the outputs of one command written all or nothing. Each file is written to a temp
file in its target folder; only when every writer has succeeded are they moved into place
with os.replace, so a failing output (a missing folder, a full disk) leaves every existing
file untouched.
"""

import csv
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from .plan import PHASE_NAMES


def write_csv(plan, path):
    """Write one row per knot (row 0 = initial state) to `path`."""
    names = plan.contact_names
    header = ["knot", "t", "phase", "x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz",
              "wx", "wy", "wz", "ax", "ay", "az", "wdx", "wdy", "wdz"]
    for name in names:
        header += [f"{name}_contact", f"{name}_fx", f"{name}_fy", f"{name}_fz",
                   f"{name}_foot_x", f"{name}_foot_y", f"{name}_foot_z"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        out = csv.writer(fh)
        out.writerow(header)
        for k in range(plan.n_knots + 1):
            row = [k, _f(plan.t[k])]
            row.append(PHASE_NAMES[plan.phase_index[k - 1]] if k else "")
            for arr in (plan.position, plan.euler, plan.velocity, plan.omega):
                row += [_f(v) for v in arr[k]]
            for arr in (plan.acceleration, plan.omega_dot):
                row += [_f(v) for v in arr[k - 1]] if k else [""] * 3
            for i in range(len(names)):
                if k:
                    row.append(int(plan.in_contact[k - 1, i]))
                    row += [_f(v) for v in plan.forces[k - 1, i]]
                    row += [_f(v) for v in plan.foot_positions[k - 1, i]]
                else:
                    row += [""] * 7
            out.writerow(row)


def _f(x):
    return repr(float(x))


def _c_array(values, fmt):
    """Nested C initialiser for a numpy array."""
    if values.ndim == 1:
        return "{" + ", ".join(fmt(v) for v in values) + "}"
    inner = ",\n  ".join(_c_array(v, fmt) for v in values)
    return "{\n  " + inner + "}"


def c_header_text(plan, prefix="SRB_JUMP_PLAN"):
    """Text of a C99 header holding the plan (sizes as macros, static const arrays)."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix):
        raise ValueError(f"prefix: {prefix!r} is not a C identifier")
    up, low = prefix.upper(), prefix.lower()
    n, c = plan.n_knots, plan.n_contacts

    def dbl(v):
        return repr(float(v))  # repr round-trips doubles exactly
    guard = f"{up}_H_"
    lines = [
        f"/* Jump plan {plan.plan_id} (format {plan.format}) for robot "
        f"{plan.robot.get('name', '')}. */",
        "/* SI units, world frame z up, ZYX angles; knot 0 of the (N+1) arrays is the initial",
        "   state, the N arrays hold knots 1..N (see srb_jump_planner/plan.py). */",
        f"#ifndef {guard}", f"#define {guard}", "",
        "#if defined(__GNUC__)", f"#define {up}_UNUSED __attribute__((unused))", "#else",
        f"#define {up}_UNUSED", "#endif", "",
        f"#define {up}_N_KNOTS {n}", f"#define {up}_N_CONTACTS {c}",
        f"#define {up}_N_PHASES {len(plan.phases)}",
        f"/* time step of the flight phase; each phase's step is in {low}_phase_dt */",
        f"#define {up}_DT {dbl(plan.dt)}", f"#define {up}_STAND_HEIGHT {dbl(plan.stand_height)}",
        f"#define {up}_MASS {dbl(plan.robot.get('mass', 0.0))}",
        f"#define {up}_DURATION {dbl(plan.t[-1])}", "",
    ]
    for i, name in enumerate(plan.contact_names):
        cname = re.sub(r"[^A-Za-z0-9_]", "_", name).upper()
        lines.append(f"#define {up}_CONTACT_{cname} {i}")
    for i, name in enumerate(PHASE_NAMES):
        lines.append(f"#define {up}_PHASE_{name.upper()} {i}")
    lines.append("")
    n1, nn, cc = f"({up}_N_KNOTS + 1)", f"{up}_N_KNOTS", f"{up}_N_CONTACTS"
    arrays = [
        ("t", plan.t, "double", f"[{n1}]"),
        ("position", plan.position, "double", f"[{n1}][3]"),
        ("euler", plan.euler, "double", f"[{n1}][3]"),
        ("velocity", plan.velocity, "double", f"[{n1}][3]"),
        ("omega", plan.omega, "double", f"[{n1}][3]"),
        ("acceleration", plan.acceleration, "double", f"[{nn}][3]"),
        ("omega_dot", plan.omega_dot, "double", f"[{nn}][3]"),
        ("forces", plan.forces, "double", f"[{nn}][{cc}][3]"),
        ("foot_positions", plan.foot_positions, "double", f"[{nn}][{cc}][3]"),
        ("in_contact", plan.in_contact.astype(int), "unsigned char", f"[{nn}][{cc}]"),
        ("phase_index", plan.phase_index.astype(int), "unsigned char", f"[{nn}]"),
        ("phase_t_start", np.array([p["t_start"] for p in plan.phases]), "double",
         f"[{up}_N_PHASES]"),
        ("phase_t_end", np.array([p["t_end"] for p in plan.phases]), "double",
         f"[{up}_N_PHASES]"),
        ("phase_dt", np.array([p.get("dt", plan.dt) for p in plan.phases]), "double",
         f"[{up}_N_PHASES]"),
    ]
    for name, values, ctype, dims in arrays:
        fmt = dbl if ctype == "double" else (lambda v: str(int(v)))
        lines.append(f"static const {ctype} {low}_{name}{dims} {up}_UNUSED = "
                     f"{_c_array(np.asarray(values), fmt)};")
        lines.append("")
    lines.append(f"#endif /* {guard} */")
    return "\n".join(lines) + "\n"


def write_c_header(plan, path, prefix="SRB_JUMP_PLAN"):
    """Write the plan as a C99 header (compiles with gcc -std=c99 -Wall -Werror)."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(c_header_text(plan, prefix))


def c_library_header_text(plans, keys, steps, prefix="SRB_JUMP_LIBRARY"):
    """Text of a C99 header holding several plans of one robot and a lookup by key.

    plans: JumpPlans with the same knot and contact counts (one NLP serves them all); keys:
    per plan its (height, forward, yaw) request; steps: the lookup scale of each key (its grid
    spacing). The arrays of `c_header_text` gain a leading [<PREFIX>_N_ENTRIES] dimension;
    `<prefix>_nearest(height, forward, yaw)` returns the entry with the smallest
    sum(((query - key) / step)^2) (ties: the lower index) and `<prefix>_find(height, forward,
    yaw, tol)` the first entry whose keys are all within tol of the query, or -1.
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix):
        raise ValueError(f"prefix: {prefix!r} is not a C identifier")
    if not plans or len(plans) != len(keys):
        raise ValueError(f"plans: need one key per plan and at least one plan, got "
                         f"{len(plans)} plans and {len(keys)} keys")
    first = plans[0]
    for p in plans[1:]:
        if (p.n_knots, p.n_contacts, len(p.phases)) != (first.n_knots, first.n_contacts,
                                                        len(first.phases)) \
                or p.contact_names != first.contact_names:
            raise ValueError(f"plans: {p.plan_id} has {p.n_knots} knots, contacts "
                             f"{p.contact_names}; {first.plan_id} has {first.n_knots}, "
                             f"{first.contact_names}: one header needs equal shapes")
    if len(steps) != 3 or not all(float(s) > 0 for s in steps):
        raise ValueError(f"steps: need three positive lookup scales, got {list(steps)}")
    up, low = prefix.upper(), prefix.lower()

    def dbl(v):
        return repr(float(v))  # repr round-trips doubles exactly

    def stack(get):
        return np.stack([np.asarray(get(p)) for p in plans])

    guard = f"{up}_H_"
    robot = first.robot.get("name", "")
    lines = [
        f"/* Jump library: {len(plans)} plans (format {first.format}) for robot {robot}. */",
        "/* SI units, world frame z up, ZYX angles. Every array has the entry first: knot 0 of",
        "   the (N+1) arrays is the initial state, the N arrays hold knots 1..N (see",
        "   srb_jump_planner/plan.py). Look an entry up with "
        f"{low}_nearest() or {low}_find(). */",
        f"#ifndef {guard}", f"#define {guard}", "",
        "#if defined(__GNUC__)", f"#define {up}_UNUSED __attribute__((unused))", "#else",
        f"#define {up}_UNUSED", "#endif", "",
        f"#define {up}_N_ENTRIES {len(plans)}", f"#define {up}_N_KNOTS {first.n_knots}",
        f"#define {up}_N_CONTACTS {first.n_contacts}",
        f"#define {up}_N_PHASES {len(first.phases)}",
        f"#define {up}_MASS {dbl(first.robot.get('mass', 0.0))}",
        f"/* keys of {low}_key: requested apex rise [m], forward displacement [m], yaw [rad] */",
        f"#define {up}_KEY_HEIGHT 0", f"#define {up}_KEY_FORWARD 1", f"#define {up}_KEY_YAW 2",
        ""]
    for i, name in enumerate(first.contact_names):
        cname = re.sub(r"[^A-Za-z0-9_]", "_", name).upper()
        lines.append(f"#define {up}_CONTACT_{cname} {i}")
    for i, name in enumerate(PHASE_NAMES):
        lines.append(f"#define {up}_PHASE_{name.upper()} {i}")
    lines.append("")
    ne, n1, nn = f"[{up}_N_ENTRIES]", f"[({up}_N_KNOTS + 1)]", f"[{up}_N_KNOTS]"
    cc, nph = f"[{up}_N_CONTACTS]", f"[{up}_N_PHASES]"
    arrays = [
        ("key", np.asarray(keys, dtype=float), "double", ne + "[3]"),
        ("key_step", np.asarray(steps, dtype=float), "double", "[3]"),
        ("stand_height", stack(lambda p: p.stand_height), "double", ne),
        ("duration", stack(lambda p: p.t[-1]), "double", ne),
        ("t", stack(lambda p: p.t), "double", ne + n1),
        ("position", stack(lambda p: p.position), "double", ne + n1 + "[3]"),
        ("euler", stack(lambda p: p.euler), "double", ne + n1 + "[3]"),
        ("velocity", stack(lambda p: p.velocity), "double", ne + n1 + "[3]"),
        ("omega", stack(lambda p: p.omega), "double", ne + n1 + "[3]"),
        ("acceleration", stack(lambda p: p.acceleration), "double", ne + nn + "[3]"),
        ("omega_dot", stack(lambda p: p.omega_dot), "double", ne + nn + "[3]"),
        ("forces", stack(lambda p: p.forces), "double", ne + nn + cc + "[3]"),
        ("foot_positions", stack(lambda p: p.foot_positions), "double", ne + nn + cc + "[3]"),
        ("in_contact", stack(lambda p: p.in_contact.astype(int)), "unsigned char",
         ne + nn + cc),
        ("phase_index", stack(lambda p: p.phase_index.astype(int)), "unsigned char", ne + nn),
        ("phase_t_start", stack(lambda p: [ph["t_start"] for ph in p.phases]), "double",
         ne + nph),
        ("phase_t_end", stack(lambda p: [ph["t_end"] for ph in p.phases]), "double", ne + nph),
        ("phase_dt", stack(lambda p: [ph.get("dt", p.dt) for ph in p.phases]), "double",
         ne + nph),
    ]
    for name, values, ctype, dims in arrays:
        fmt = dbl if ctype == "double" else (lambda v: str(int(v)))
        lines.append(f"static const {ctype} {low}_{name}{dims} {up}_UNUSED = "
                     f"{_c_array(np.asarray(values), fmt)};")
        lines.append("")
    ids = ", ".join('"' + re.sub(r'[^A-Za-z0-9_.:-]', "_", p.plan_id) + '"' for p in plans)
    lines += [f"static const char *const {low}_plan_id{ne} {up}_UNUSED = {{{ids}}};", ""]
    lines += [
        "/* The entry nearest to the query in grid steps (sum of ((query - key) / key_step)^2);",
        "   a tie goes to the lower index. */",
        f"static inline int {low}_nearest(double height, double forward, double yaw)",
        "{",
        "  const double q[3] = {height, forward, yaw};",
        "  int best = 0, i, k;",
        "  double best_d = -1.0;",
        f"  for (i = 0; i < {up}_N_ENTRIES; ++i) {{",
        "    double d = 0.0;",
        "    for (k = 0; k < 3; ++k) {",
        f"      const double e = (q[k] - {low}_key[i][k]) / {low}_key_step[k];",
        "      d += e * e;",
        "    }",
        "    if (best_d < 0.0 || d < best_d) {",
        "      best = i;",
        "      best_d = d;",
        "    }",
        "  }",
        "  return best;",
        "}",
        "",
        "/* The first entry whose three keys are all within tol of the query, or -1. */",
        f"static inline int {low}_find(double height, double forward, double yaw, double tol)",
        "{",
        "  const double q[3] = {height, forward, yaw};",
        "  int i, k;",
        f"  for (i = 0; i < {up}_N_ENTRIES; ++i) {{",
        "    int match = 1;",
        "    for (k = 0; k < 3; ++k) {",
        f"      const double e = q[k] - {low}_key[i][k];",
        "      if (e > tol || -e > tol) {",
        "        match = 0;",
        "      }",
        "    }",
        "    if (match) {",
        "      return i;",
        "    }",
        "  }",
        "  return -1;",
        "}",
        "",
        f"#endif /* {guard} */"]
    return "\n".join(lines) + "\n"


def write_c_library_header(plans, keys, steps, path, prefix="SRB_JUMP_LIBRARY"):
    """Write several plans and their lookup as one C99 header (see c_library_header_text)."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(c_library_header_text(plans, keys, steps, prefix))


def write_plot(plan, path):
    """PNG figure: CoM height and horizontal motion, attitude, per-contact forces, phases."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, tk = plan.t, plan.t[1:]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    shades = {"push": "#d8e8f8", "flight": "#fde8c8", "landing": "#dcf2dc"}

    def shade(ax):
        for ph in plan.phases:
            ax.axvspan(ph["t_start"], ph["t_end"], color=shades.get(ph["name"], "#eeeeee"),
                       alpha=0.7, lw=0, label=ph["name"] if ax is axes[0] else None)

    ax = axes[0]
    shade(ax)
    ax.plot(t, plan.position[:, 2], "k", label="CoM z")
    ax.axhline(plan.stand_height, color="gray", ls=":", lw=1)
    if "takeoff_height" in plan.metrics:
        ax.axhline(plan.metrics["takeoff_height"], color="gray", ls="--", lw=1,
                   label="take-off")
    ax.set_ylabel("height [m]")
    ax.legend(loc="upper right", fontsize=8, ncol=4)
    ax.set_title(f"jump plan {plan.plan_id}: rise {plan.metrics.get('rise', 0) * 100:.1f} cm "
                 f"over the stand height (flight rise "
                 f"{plan.metrics.get('flight_rise', 0) * 100:.1f} cm)")

    ax = axes[1]
    shade(ax)
    ax.plot(t, plan.position[:, 0], label="CoM x")
    ax.plot(t, plan.position[:, 1], label="CoM y")
    # Contact points in stance: rolling wheels move under the body, point feet stay put.
    for i, name in enumerate(plan.contact_names):
        stance = np.where(plan.in_contact[:, i], plan.foot_positions[:, i, 0], np.nan)
        ax.plot(tk, stance, ls=":", lw=1.2, label=f"{name} x")
    ax.set_ylabel("horizontal [m]")
    ax.legend(loc="upper left", fontsize=8)
    _min_span(ax, plan.position[:, :2], 0.02)

    ax = axes[2]
    shade(ax)
    for i, lab in enumerate(("roll", "pitch", "yaw")):
        ax.plot(t, plan.euler[:, i], label=lab)
    ax.set_ylabel("attitude [rad]")
    ax.legend(loc="upper left", fontsize=8)
    _min_span(ax, plan.euler, 0.1)

    ax = axes[3]
    shade(ax)
    for i, name in enumerate(plan.contact_names):
        for a, ls in zip(range(3), ("--", ":", "-")):
            ax.step(tk, plan.forces[:, i, a], where="pre", ls=ls,
                    label=f"{name} f{'xyz'[a]}")
    ax.set_ylabel("force [N]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _min_span(ax, values, span):
    """Keep at least `span` of y range, so solver round-off is not drawn as motion."""
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span / 2, mid + span / 2)


class OutputError(Exception):
    """An output file could not be written; the message names the option and the path."""

    def __init__(self, option, path, reason, outcome="nothing was written"):
        """Record the command-line option, the path and why it could not be written."""
        super().__init__(f"{option}: cannot write {path}: {reason}; {outcome}")
        self.option, self.path, self.reason = option, str(path), reason


class OutputSet:
    """Files of one command, written all or nothing (temp files, then os.replace).

    add(option, path, writer) checks the path at once (the folder exists and is writable, the
    path is not a folder, no two outputs share a path), so a command can refuse a bad path
    before it does its work; commit() calls each writer(temp_path) and moves the files into
    place only when all of them succeeded. The temp file keeps the target's extension
    (matplotlib picks the image format from it) and the result gets the permissions of the
    file it replaces (a new file: 0666 minus the umask).
    """

    def __init__(self):
        """An empty set of outputs."""
        self._items = []

    def __len__(self):
        """Number of outputs added."""
        return len(self._items)

    @property
    def paths(self):
        """Target paths in the order they were added."""
        return [str(path) for _, path, _ in self._items]

    def add(self, option, path, writer):
        """Register `writer(path)` for `path` (skipped if path is None); OutputError if bad."""
        if path is None or path == "":
            return
        target = Path(path)
        folder = target.parent
        if any(target.resolve() == p.resolve() for _, p, _ in self._items):
            raise OutputError(option, path, "the same path is given for another output")
        if target.is_dir():
            raise OutputError(option, path, "it is a folder")
        if not folder.is_dir():
            raise OutputError(option, path, f"folder {folder} does not exist")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise OutputError(option, path, f"folder {folder} is not writable")
        self._items.append((option, target, writer))

    def commit(self):
        """Write every output to a temp file, then move all into place; OutputError if any fails.

        Returns the target paths written.
        """
        staged = []
        try:
            for option, target, writer in self._items:
                fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.",
                                           suffix=f".tmp{target.suffix}")
                os.close(fd)
                staged.append((option, target, tmp))
                try:
                    writer(tmp)
                    os.chmod(tmp, _mode_for(target))
                except OSError as exc:
                    raise OutputError(option, target, exc.strerror or str(exc)) from None
                except Exception as exc:  # noqa: BLE001 - e.g. an image format matplotlib lacks
                    raise OutputError(option, target, f"{type(exc).__name__}: {exc}") from None
            done = []
            for option, target, tmp in staged:
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    outcome = (f"already in place: {', '.join(done)}" if done
                               else "nothing was written")
                    raise OutputError(option, target, exc.strerror or str(exc), outcome) from None
                done.append(str(target))
        finally:
            for _, _, tmp in staged:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        return self.paths


def _mode_for(target):
    """Permissions for a file that replaces `target`: its own, or 0666 minus the umask."""
    try:
        return os.stat(target).st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask
