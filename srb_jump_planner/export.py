"""Plan writers besides JSON: CSV (one row per knot), a C header, and a figure.

CSV columns: knot, t, phase, x y z, roll pitch yaw, vx vy vz, wx wy wz, ax ay az,
wdx wdy wdz, then per contact <name>_contact, <name>_fx/_fy/_fz, <name>_foot_x/_y/_z, then,
when the plan has a joint trajectory, per joint <joint>_q [rad], <joint>_dq [rad/s],
<joint>_tau [N m]. Row 0 is the given initial state: its knot-only fields (acceleration,
forces, contact, phase) are empty; the joint columns are filled in every row.

C header: sizes as macros (<PREFIX>_N_KNOTS, <PREFIX>_N_CONTACTS, <PREFIX>_N_JOINTS,
<PREFIX>_DT, ...) and `static const` arrays with the same names and shapes as the JSON keys,
so simulator or firmware code can include the plan instead of copying numbers by hand. The
joint trajectory is <prefix>_joint_names[N_JOINTS] and <prefix>_joint_position, _velocity,
_effort [(N_KNOTS + 1)][N_JOINTS], with <PREFIX>_JOINT_<NAME> indices; a plan without one has
N_JOINTS 0 and no joint arrays (C has no empty arrays). A library header
(`c_library_header_text`, written by `srb-jump library`) holds several plans of one robot with
the entry as the arrays' first index, and lookups by (height, forward, yaw).

OutputSet: the outputs of one command, checked before the command's work and written all or
nothing after it. Each output is written to a temp file first; only when every writer has
succeeded are they put in place, so a failing output (a missing folder, a full disk) leaves
every existing file untouched. A regular file is replaced (os.replace of a temp file in its
folder; through a symlink, the link's target), a character device, FIFO or /dev/stdout is
written through and never replaced. A path ending in '/', a folder, a block device, an
unwritable or full folder and a plot without an image extension (IMAGE_FORMATS; a device
without one gets PNG) are refused up front.
"""

import csv
import os
import re
import shutil
import stat
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .plan import PlanMetrics
from .safe_io import shorten
from .schedule import PHASE_NAMES, Phase


def write_csv(plan, path):
    """Write one row per knot (row 0 = initial state) to `path`."""
    names = plan.contact_names
    header = ["knot", "t", "phase", "x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz",
              "wx", "wy", "wz", "ax", "ay", "az", "wdx", "wdy", "wdz"]
    for name in names:
        header += [f"{name}_contact", f"{name}_fx", f"{name}_fy", f"{name}_fz",
                   f"{name}_foot_x", f"{name}_foot_y", f"{name}_foot_z"]
    joints = plan.joints
    for name in plan.joint_names:
        header += [f"{name}_q", f"{name}_dq", f"{name}_tau"]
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
            if joints is not None:
                for q, dq, tau in zip(joints.position[k], joints.velocity[k], joints.effort[k]):
                    row += [_f(q), _f(dq), _f(tau)]
            out.writerow(row)


def _f(x):
    return repr(float(x))


def _step(span, plan):
    """A phase's time step [s]; a file without it has the flight step for every phase."""
    return plan.dt if span.dt is None else span.dt


def _c_name(name):
    """A contact or joint name as part of a C macro name."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name).upper()


def _c_string(text):
    """A C string literal of a name (characters outside [A-Za-z0-9_.:-] become '_')."""
    return '"' + re.sub(r"[^A-Za-z0-9_.:-]", "_", text) + '"'


def _check_joint_names(names, what):
    """Joint names must stay distinct as C macro names."""
    macros = [_c_name(n) for n in names]
    if len(set(macros)) != len(macros):
        raise ValueError(f"{what}: joint names {list(names)} collide as C macro names")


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
    joints = plan.joints
    _check_joint_names(plan.joint_names, "plan")

    def dbl(v):
        return repr(float(v))  # repr round-trips doubles exactly
    guard = f"{up}_H_"
    lines = [
        f"/* Jump plan {plan.plan_id} (format {plan.format}) for robot "
        f"{plan.robot_name}. */",
        "/* SI units, world frame z up, ZYX angles; knot 0 of the (N+1) arrays is the initial",
        "   state, the N arrays hold knots 1..N (see srb_jump_planner/plan.py). */",
        f"#ifndef {guard}", f"#define {guard}", "",
        "#if defined(__GNUC__)", f"#define {up}_UNUSED __attribute__((unused))", "#else",
        f"#define {up}_UNUSED", "#endif", "",
        f"#define {up}_N_KNOTS {n}", f"#define {up}_N_CONTACTS {c}",
        f"#define {up}_N_PHASES {len(plan.phases)}",
        f"/* joints of {low}_joint_position/_velocity/_effort (0: the plan has none) */",
        f"#define {up}_N_JOINTS {len(plan.joint_names)}",
        f"/* time step of the flight phase; each phase's step is in {low}_phase_dt */",
        f"#define {up}_DT {dbl(plan.dt)}", f"#define {up}_STAND_HEIGHT {dbl(plan.stand_height)}",
        f"#define {up}_MASS {dbl(plan.mass)}",
        f"#define {up}_DURATION {dbl(plan.t[-1])}",
        "/* 1: knot states are those of the forces held over each step (zero-order hold);",
        "   0: the seed's semi-implicit Euler, knot velocities are interval means */",
        f"#define {up}_ZERO_ORDER_HOLD {int(plan.integration == 'zero_order_hold')}", "",
    ]
    for i, name in enumerate(plan.contact_names):
        lines.append(f"#define {up}_CONTACT_{_c_name(name)} {i}")
    for i, name in enumerate(plan.joint_names):
        lines.append(f"#define {up}_JOINT_{_c_name(name)} {i}")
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
        ("phase_t_start", np.array([p.t_start for p in plan.phases]), "double",
         f"[{up}_N_PHASES]"),
        ("phase_t_end", np.array([p.t_end for p in plan.phases]), "double",
         f"[{up}_N_PHASES]"),
        ("phase_dt", np.array([_step(p, plan) for p in plan.phases]), "double",
         f"[{up}_N_PHASES]"),
    ]
    if joints is not None:
        jj = f"[{up}_N_JOINTS]"
        arrays += [("joint_position", joints.position, "double", f"[{n1}]{jj}"),
                   ("joint_velocity", joints.velocity, "double", f"[{n1}]{jj}"),
                   ("joint_effort", joints.effort, "double", f"[{n1}]{jj}")]
    for name, values, ctype, dims in arrays:
        fmt = dbl if ctype == "double" else (lambda v: str(int(v)))
        lines.append(f"static const {ctype} {low}_{name}{dims} {up}_UNUSED = "
                     f"{_c_array(np.asarray(values), fmt)};")
        lines.append("")
    if joints is not None:
        names = ", ".join(_c_string(j) for j in joints.names)
        lines += [f"static const char *const {low}_joint_names[{up}_N_JOINTS] {up}_UNUSED = "
                  f"{{{names}}};", ""]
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
        if p.joint_names != first.joint_names:
            raise ValueError(f"plans: {p.plan_id} has joints {p.joint_names}, "
                             f"{first.plan_id} {first.joint_names}: one header needs the same "
                             f"joints in every plan (or none)")
    _check_joint_names(first.joint_names, "plans")
    if len(steps) != 3 or not all(float(s) > 0 for s in steps):
        raise ValueError(f"steps: need three positive lookup scales, got {list(steps)}")
    up, low = prefix.upper(), prefix.lower()

    def dbl(v):
        return repr(float(v))  # repr round-trips doubles exactly

    def stack(get):
        return np.stack([np.asarray(get(p)) for p in plans])

    guard = f"{up}_H_"
    robot = first.robot_name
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
        f"/* joints of {low}_joint_position/_velocity/_effort (0: the plans have none) */",
        f"#define {up}_N_JOINTS {len(first.joint_names)}",
        f"#define {up}_MASS {dbl(first.mass)}",
        f"/* keys of {low}_key: requested apex rise [m], forward displacement [m], yaw [rad] */",
        f"#define {up}_KEY_HEIGHT 0", f"#define {up}_KEY_FORWARD 1", f"#define {up}_KEY_YAW 2",
        ""]
    for i, name in enumerate(first.contact_names):
        lines.append(f"#define {up}_CONTACT_{_c_name(name)} {i}")
    for i, name in enumerate(first.joint_names):
        lines.append(f"#define {up}_JOINT_{_c_name(name)} {i}")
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
        ("phase_t_start", stack(lambda p: [ph.t_start for ph in p.phases]), "double",
         ne + nph),
        ("phase_t_end", stack(lambda p: [ph.t_end for ph in p.phases]), "double", ne + nph),
        ("phase_dt", stack(lambda p: [_step(ph, p) for ph in p.phases]), "double",
         ne + nph),
    ]
    if first.joints is not None:
        jj = f"[{up}_N_JOINTS]"
        arrays += [(f"joint_{key}", stack(lambda p, key=key: getattr(p.joints, key)), "double",
                    ne + n1 + jj) for key in ("position", "velocity", "effort")]
    for name, values, ctype, dims in arrays:
        fmt = dbl if ctype == "double" else (lambda v: str(int(v)))
        lines.append(f"static const {ctype} {low}_{name}{dims} {up}_UNUSED = "
                     f"{_c_array(np.asarray(values), fmt)};")
        lines.append("")
    ids = ", ".join(_c_string(p.plan_id) for p in plans)
    lines += [f"static const char *const {low}_plan_id{ne} {up}_UNUSED = {{{ids}}};", ""]
    if first.joints is not None:
        names = ", ".join(_c_string(j) for j in first.joints.names)
        lines += [f"static const char *const {low}_joint_names[{up}_N_JOINTS] {up}_UNUSED = "
                  f"{{{names}}};", ""]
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
    """Figure of CoM height and horizontal motion, attitude, per-contact forces, phases.

    The extension of `path` picks the format (matplotlib: .png, .svg, .pdf, .jpg).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, tk = plan.t, plan.t[1:]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    shades = {Phase.PUSH: "#d8e8f8", Phase.FLIGHT: "#fde8c8", Phase.LANDING: "#dcf2dc"}

    def shade(ax):
        for ph in plan.phases:
            ax.axvspan(ph.t_start, ph.t_end, color=shades.get(ph.phase, "#eeeeee"),
                       alpha=0.7, lw=0, label=ph.name if ax is axes[0] else None)

    ax = axes[0]
    shade(ax)
    ax.plot(t, plan.position[:, 2], "k", label="CoM z")
    ax.axhline(plan.stand_height, color="gray", ls=":", lw=1)
    metrics = plan.metrics or PlanMetrics()
    if metrics.takeoff_height is not None:
        ax.axhline(metrics.takeoff_height, color="gray", ls="--", lw=1, label="take-off")
    ax.set_ylabel("height [m]")
    ax.legend(loc="upper right", fontsize=8, ncol=4)
    ax.set_title(f"jump plan {plan.plan_id}: rise {(metrics.rise or 0) * 100:.1f} cm "
                 f"over the stand height (flight rise "
                 f"{(metrics.flight_rise or 0) * 100:.1f} cm)")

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


IMAGE_FORMATS = (".png", ".svg", ".pdf", ".jpg", ".jpeg")
# Options whose output is an image unless add() is given other formats.
DEFAULT_FORMATS = {"--plot": IMAGE_FORMATS}
# A folder with less free space is refused before the work; a file system that fills while
# the outputs are written still fails cleanly (the temp files are removed).
MIN_FREE_BYTES = 64 * 1024
# Paths that name one of this process's open descriptors: written through that descriptor,
# so `--out /dev/stdout > plan.json` appends where stdout is, like the usual tools.
_FD_PATH = re.compile(r"/dev/(stdout|stderr|fd/(\d+))|/proc/self/fd/(\d+)")


class OutputError(Exception):
    """An output file could not be written; the message names the option and the path."""

    def __init__(self, option, path, reason, outcome="nothing was written"):
        """Record the command-line option, the path and why it could not be written."""
        super().__init__(f"{option}: cannot write {path}: {reason}; {outcome}")
        self.option, self.path, self.reason = option, str(path), reason


@dataclass
class OutputTarget:
    """Where one output goes, as found by check_output_path.

    stream: written through (a character device, a FIFO, an open descriptor) rather than
    replaced; dest: the file to replace (a symlink's resolved target) or the path to open;
    fd: the descriptor of /dev/stdout, /dev/fd/N; suffix: the extension of the temp file the
    writer fills (it picks the image format).
    """

    option: str
    path: str
    dest: str
    suffix: str
    stream: bool = False
    fd: object = None


def check_output_path(option, path, formats=None, stream_default=True):
    """Check that `path` can take an output before any work is done; OutputTarget or OutputError.

    Refused: a path ending in '/', a folder, a block device or socket, a missing or
    unwritable folder (a real probe file, so a read-only mount fails for root too), a folder
    with less than MIN_FREE_BYTES free, and, with `formats` (extensions such as
    IMAGE_FORMATS), a name without one of them. A device, FIFO or descriptor path with no
    extension gets formats[0] when `stream_default` (PNG for a plot), else it is refused.
    """
    text = os.fspath(path)
    if formats is None:
        formats = DEFAULT_FORMATS.get(option)
    if text.endswith(("/", os.sep)):
        raise OutputError(option, text, "the path ends in '/', which names a folder; give a "
                          "file name")
    fd = _fd_number(text)
    if fd is not None:
        try:
            st = os.fstat(fd)
        except OSError:
            raise OutputError(option, text, f"file descriptor {fd} is not open") from None
        mode = st.st_mode
        if stat.S_ISDIR(mode):
            raise OutputError(option, text, "it is a folder")
        return OutputTarget(option, text, text, _suffix(option, text, "", formats, True,
                                                        stream_default), True, fd)
    try:
        st = os.stat(text)
    except FileNotFoundError:
        st = None
    except NotADirectoryError:
        raise OutputError(option, text, f"{os.path.dirname(text)} is not a folder") from None
    except OSError as exc:
        raise OutputError(option, text, exc.strerror or str(exc)) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        mode = st.st_mode
        if stat.S_ISDIR(mode):
            raise OutputError(option, text, "it is a folder")
        if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
            if not os.access(text, os.W_OK):
                raise OutputError(option, text, "the device is not writable")
            return OutputTarget(option, text, text, _suffix(option, text, "", formats, True,
                                                            stream_default), True)
        kind = "a block device" if stat.S_ISBLK(mode) else \
            "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
        raise OutputError(option, text, f"it is {kind}; give a file, a character device or "
                          "a FIFO")
    # A regular file, or a new one; through a symlink, its target (a dangling link's target
    # is created), so the link itself stays.
    dest = os.path.realpath(text)
    probe_folder(option, text, os.path.dirname(dest))
    return OutputTarget(option, text, dest, _suffix(option, text, dest, formats, False,
                                                    stream_default))


OUTPUT_ROOT = "out"   # the working folder's outputs folder: made when missing


def probe_folder(option, path, folder):
    """Refuse (OutputError) a folder that is missing, not writable or nearly full.

    `out/` in the working folder, and any folder under it, is made when missing: it is where
    the commands' default and documented outputs go. Any other missing folder is refused, as
    a likely typo. Writability is tested by creating and removing a file: os.access says yes
    to root even on a read-only mount.
    """
    folder = os.fspath(folder) or "."
    outputs = Path.cwd() / OUTPUT_ROOT
    target = Path(os.path.abspath(folder))
    if not os.path.isdir(folder) and (target == outputs or outputs in target.parents):
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise OutputError(option, path, f"cannot make folder {folder} "
                              f"({exc.strerror or exc})") from None
    if not os.path.isdir(folder):
        if os.path.exists(folder):
            raise OutputError(option, path, f"{folder} is not a folder")
        raise OutputError(option, path, f"folder {folder} does not exist")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".srb-jump-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(option, path, f"folder {folder} is not writable "
                          f"({exc.strerror or exc})") from None
    free = free_bytes(folder)
    if free is not None and free < MIN_FREE_BYTES:
        raise OutputError(option, path, f"folder {folder} has {free // 1024} KiB free, below "
                          f"the {MIN_FREE_BYTES // 1024} KiB an output needs")


def free_bytes(folder):
    """Bytes this process may still write in `folder` (None when the file system won't say)."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    if st.f_blocks == 0:
        return None
    blocks = st.f_bfree if os.geteuid() == 0 else st.f_bavail
    return blocks * st.f_frsize


def _fd_number(text):
    match = _FD_PATH.fullmatch(text)
    if match is None:
        return None
    if match.group(1) in ("stdout", "stderr"):
        return 1 if match.group(1) == "stdout" else 2
    return int(match.group(2) or match.group(3))


def _suffix(option, text, dest, formats, stream, stream_default):
    """Extension of the temp file: the path's own (or its link target's), checked."""
    given = Path(text).suffix
    if not formats:
        return given
    allowed = tuple(f.lower() for f in formats)
    if given.lower() in allowed:
        return given
    if dest and Path(dest).suffix.lower() in allowed:
        return Path(dest).suffix
    if stream and not given and stream_default:
        return formats[0]
    names = ", ".join(formats)
    if given:
        raise OutputError(option, text, f"'{given}' is not one of the formats {names}")
    raise OutputError(option, text, f"the name has no extension; end it in one of {names} "
                      "(the extension picks the format)")


class OutputSet:
    """Files of one command, written all or nothing, each the way the usual tools write it.

    add(option, path, writer, formats=None) checks the path at once (check_output_path: the
    folder exists, is writable and has space, the path is not a folder, no two outputs share a
    file, an image has an image extension), so a command refuses a bad path before it does
    its work. commit() calls each writer(temp_path) and puts the outputs in place only when
    every writer succeeded:

    - a regular file (new, or existing, also through a symlink) is written to a temp file in
      its folder and moved over it with os.replace; it keeps the mode and owner of the file
      it replaces (a new file: 0666 minus the umask); a symlink stays and its target changes;
    - a character device (/dev/null), a FIFO or an open descriptor (/dev/stdout, /dev/fd/N)
      is written through: the content is copied into it, it is never replaced.

    The temp file keeps the output's extension (matplotlib picks the image format from it);
    a device or pipe without an image extension gets PNG (formats[0]).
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
        return [target.path for target, _ in self._items]

    def add(self, option, path, writer, formats=None):
        """Register `writer(path)` for `path` (skipped if path is None); OutputError if bad.

        formats: allowed extensions, e.g. IMAGE_FORMATS (default: DEFAULT_FORMATS of the
        option, so --plot is an image; any extension otherwise).
        """
        if path is None or path == "":
            return
        target = check_output_path(option, path, formats)
        if not target.stream and any(not t.stream and t.dest == target.dest
                                     for t, _ in self._items):
            raise OutputError(option, path, "the same path is given for another output")
        self._items.append((target, writer))

    def commit(self):
        """Write every output to a temp file, then put all in place; OutputError if any fails.

        Returns the target paths written.
        """
        staged = []
        try:
            for target, writer in self._items:
                if target.stream:
                    fd, tmp = tempfile.mkstemp(prefix="srb-jump-out-", suffix=target.suffix)
                else:
                    dest = Path(target.dest)
                    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.stem}.",
                                               suffix=f".tmp{target.suffix}")
                os.close(fd)
                staged.append((target, tmp))
                try:
                    writer(tmp)
                    if not target.stream:
                        _keep_mode_and_owner(tmp, target.dest)
                except OSError as exc:
                    raise OutputError(target.option, target.path,
                                      _reason(exc, tmp, target.path)) from None
                except Exception as exc:  # noqa: BLE001 - e.g. an image format matplotlib lacks
                    raise OutputError(target.option, target.path,
                                      _reason(exc, tmp, target.path)) from None
            done = []
            # Devices, pipes and descriptors first: a write there can fail (a full device, a
            # closed pipe) and cannot be taken back; a rename within a folder needs no space.
            for target, tmp in sorted(staged, key=lambda item: not item[0].stream):
                try:
                    if target.stream:
                        _write_through(tmp, target)
                    else:
                        os.replace(tmp, target.dest)
                except OSError as exc:
                    outcome = (f"already written: {', '.join(done)}" if done
                               else "nothing was written")
                    raise OutputError(target.option, target.path,
                                      _reason(exc, tmp, target.path), outcome) from None
                done.append(target.path)
        finally:
            for _, tmp in staged:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        return self.paths


def _reason(exc, tmp, path):
    """One line: the OS error text, or the exception's, naming the target instead of the temp."""
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror
    else:
        name = "" if isinstance(exc, OSError) else f"{type(exc).__name__}: "
        text = name + str(exc).replace(str(tmp), str(path))
    return shorten(text, 300, one_line=True, count=False)


def _write_through(tmp, target):
    """Copy the staged output into a device, FIFO or open descriptor."""
    with open(tmp, "rb") as src:
        if target.fd is None:
            with open(target.dest, "wb") as dst:
                shutil.copyfileobj(src, dst)
            return
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()  # what the command printed so far comes first
            except (OSError, ValueError):
                pass
        while chunk := src.read(1 << 16):
            view = memoryview(chunk)
            while view:
                view = view[os.write(target.fd, view):]


def _keep_mode_and_owner(tmp, dest):
    """Give the temp file the mode (and, as root, the owner) of the file it will replace."""
    try:
        st = os.stat(dest)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        return
    os.chmod(tmp, st.st_mode & 0o7777)
    if os.geteuid() == 0:
        try:
            os.chown(tmp, st.st_uid, st.st_gid)
        except OSError:
            pass
