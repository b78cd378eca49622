"""Planned vs achieved from a recorded bag: CoM rise, forward motion, pitch, forces, JumpResult.

Pure `rosbags` + numpy (matplotlib only when plotting); no rclpy.

A bag whose recording was cut short (no MCAP summary or footer, metadata.yaml stale or missing)
is read as it is: its complete chunks are copied into a complete bag in a temp folder, which is
analysed; the report says so (`cut_short`, `cut_short_reason`, `recovered`). The bag itself is
not changed (`srb-jump bag recover BAG` does that).

Achieved motion: the whole-robot CoM from /tf's `odom` -> `com` where the bag has it (bags
since the frame tree), else /odom's pose: the CoM in bags whose /odom child frame is `com`,
the base (`base_link`, a few mm from the CoM's rise) in bags without /tf.

Time base: header stamps when /odom carries them (the simulator's time), else receive times.
Messages without a header (/jump_trigger) are mapped onto that base through /odom's receive
times. The plan's time 0 (knot 0) is aligned with the start of the jump: the first PUSH in
/sim/status, refined to the /jump_trigger that fell between the last status before it and it;
without a PUSH status, the trigger itself.
"""

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from srb_jump_planner.rotation import quat_to_euler_zyx
from srb_jump_planner.schedule import Phase

PLAN_TOPIC = "/jump_trajectory"
RESULT_TOPIC = "/jump_result"
TRIGGER_TOPIC = "/jump_trigger"
STATUS_TOPIC = "/sim/status"
FORCES_TOPIC = "/sim/contact_forces"
ODOM_TOPIC = "/odom"
TF_TOPIC = "/tf"
COM_FRAME = "com"  # sim_node's odom -> com on /tf: the whole-robot CoM
TOPICS = (PLAN_TOPIC, RESULT_TOPIC, TRIGGER_TOPIC, STATUS_TOPIC, FORCES_TOPIC, ODOM_TOPIC,
          TF_TOPIC)
PUSH = Phase.PUSH.mode  # SimStatus.mode of the push

RESULT_FIELDS = ("plan_id", "success", "fell", "planned_apex", "achieved_apex", "apex_error",
                 "landing_error", "yaw_error", "max_abs_pitch", "max_abs_roll", "tracking_rms",
                 "settled")


class BagError(ValueError):
    """The bag cannot be analysed: missing, unreadable, or without a plan or odometry."""


@dataclass
class Jump:
    """One jump from a bag: the report (JSON-able) and the aligned series for plotting."""

    report: dict
    series: dict = field(default_factory=dict)


def _state(path):
    from srb_jump_ros.bag.recorder import BagFormatError, inspect_bag

    try:
        return inspect_bag(path)
    except BagFormatError as exc:
        raise BagError(f"bag: {exc}") from None


def _read_complete(path, topics):
    from rosbags.highlevel import AnyReader, AnyReaderError

    from srb_jump_ros.bag.recorder import project_typestore

    out = {t: [] for t in topics}
    counts = {}
    try:
        with AnyReader([path], default_typestore=project_typestore()) as reader:
            for conn in reader.connections:
                counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
            conns = [c for c in reader.connections if c.topic in out]
            for conn, stamp, raw in reader.messages(connections=conns):
                out[conn.topic].append((stamp, reader.deserialize(raw, conn.msgtype)))
    except AnyReaderError as exc:
        raise BagError(f"bag: cannot read '{path}': {exc}") from None
    return out, counts


def _read(bag_path, topics):
    """(messages, counts, path read, None or what was recovered from a cut-short bag)."""
    from srb_jump_ros.bag.recorder import BagFormatError, recover_copy

    state = _state(bag_path)
    if not state.cut_short:
        return (*_read_complete(state.path, topics), state.path, None)
    with tempfile.TemporaryDirectory(prefix="srb_jump_analyze-") as tmp:
        copy = Path(tmp) / (state.path.stem if state.standalone else state.path.name)
        try:
            stats = recover_copy(state, copy)
        except BagFormatError as exc:
            raise BagError(f"bag: {exc}") from None
        out, counts = _read_complete(copy, topics)
    cut = {"reason": state.problem, "messages": stats["messages"],
           "dropped_bytes": stats["size"] - stats["end"] if not state.complete else 0,
           "bad_chunks": stats["bad_chunks"]}
    return out, counts, state.path, cut


def read_bag(bag_path, topics=TOPICS):
    """Messages of `topics` in a bag: ({topic: [(receive_ns, msg), ...]}, {topic: count}).

    The counts cover every topic of the bag. Messages are deserialised with the definitions
    embedded in the bag (falling back to ROS 2 Jazzy + srb_jump_msgs for bags without them).
    A bag cut short is read up to its last complete chunk.
    """
    out, counts, _, _ = _read(bag_path, topics)
    return out, counts


def _stamp(msg):
    s = msg.header.stamp
    return s.sec + s.nanosec * 1e-9


def _vec(v):
    return [v.x, v.y, v.z]


def _com_track(tf_messages):
    """(stamps, positions) of the odom -> com transforms on /tf, in time order; None if few."""
    track = sorted((_stamp(t), _vec(t.transform.translation)) for _, m in tf_messages
                   for t in m.transforms if t.child_frame_id == COM_FRAME)
    if len(track) < 2:
        return None
    return np.array([t for t, _ in track]), np.array([p for _, p in track])


def _heading_frame(dxy, yaw0):
    """Rotate world-frame displacements (.., 2) into the frame of the start heading."""
    c, s = math.cos(yaw0), math.sin(yaw0)
    return np.stack([c * dxy[..., 0] + s * dxy[..., 1], -s * dxy[..., 0] + c * dxy[..., 1]], -1)


class _TimeBase:
    """Maps receive times onto the odometry's time base (header stamps or receive times)."""

    def __init__(self, odom):
        log = np.array([n * 1e-9 for n, _ in odom])
        stamps = np.array([_stamp(m) for _, m in odom])
        # Stamps that go back in time (a /sim/reset restarts the simulated clock) cannot order
        # the bag: receive times then.
        self.stamped = bool(np.any(stamps != 0.0)) and bool(np.all(np.diff(stamps) >= 0.0))
        self.name = "header stamps" if self.stamped else "receive times"
        self.restarted = bool(np.any(np.diff(stamps) < 0.0))
        self._log, self._offset = log, stamps - log

    def of_log(self, receive_ns):
        t = receive_ns * 1e-9
        return t + float(np.interp(t, self._log, self._offset)) if self.stamped else t

    def of_msg(self, receive_ns, msg):
        if self.stamped and (msg.header.stamp.sec or msg.header.stamp.nanosec):
            return _stamp(msg)
        return self.of_log(receive_ns)


def _choose_plan(plans, results, plan_id):
    if not plans:
        raise BagError(f"bag has no plan: no message on {PLAN_TOPIC} (record it with the "
                       f"planner running; it is latched, so starting the recorder late is fine)")
    ids = [m.plan_id for _, m in plans]
    if plan_id is not None:
        if plan_id not in ids:
            raise BagError(f"plan_id: '{plan_id}' not in bag (plans: {', '.join(ids)})")
        return [p for p in plans if p[1].plan_id == plan_id][-1]
    for _, res in reversed(results):
        if res.plan_id in ids:
            return [p for p in plans if p[1].plan_id == res.plan_id][-1]
    return plans[-1]


def _jump_start(plan_id, plan_time, statuses, triggers, odom_t0, warnings, result_time=None):
    """(t0, source): the time of the plan's knot 0 on the bag's time base.

    Among several PUSH phases the one of `plan_id` is taken, the last before its JumpResult
    (`result_time`) when there is one.
    """
    starts = []  # (t_push, t_previous_status, armed plan id)
    prev = None
    for t, msg in statuses:
        if msg.mode == PUSH and (prev is None or prev[1].mode != PUSH):
            armed = msg.armed_plan_id or (prev[1].armed_plan_id if prev else "")
            starts.append((t, prev[0] if prev else -math.inf, armed))
        prev = (t, msg)
    if starts:
        mine = [s for s in starts if s[2] == plan_id] or [s for s in starts if s[0] >= plan_time]
        mine = mine or starts
        before = [s for s in mine if result_time is not None and s[0] <= result_time]
        t_push, t_before, _ = before[-1] if before else mine[0]
        inside = [t for t in triggers if t_before < t <= t_push]
        if inside:
            return inside[-1], f"{TRIGGER_TOPIC} just before the PUSH in {STATUS_TOPIC}"
        return t_push, f"PUSH start in {STATUS_TOPIC}"
    after = [t for t in triggers if t >= plan_time] or triggers
    if after:
        return after[0], f"{TRIGGER_TOPIC} (no PUSH in {STATUS_TOPIC})"
    warnings.append(f"no PUSH in {STATUS_TOPIC} and no {TRIGGER_TOPIC}: plan aligned with the "
                    f"first {ODOM_TOPIC} sample; achieved numbers are not meaningful")
    return odom_t0, f"first {ODOM_TOPIC} sample"


def _plan_series(plan):
    pts = plan.points
    if not pts:
        raise BagError(f"plan '{plan.plan_id}' has no points")
    t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts])
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in pts])
    euler = np.array([_vec(p.euler) for p in pts])
    ncontact = len(plan.contact_names)
    forces = np.array([[_vec(f) for f in p.forces] if len(p.forces) else
                       np.zeros((ncontact, 3)) for p in pts]).reshape(len(pts), ncontact, 3)
    contact = np.array([list(p.in_contact) if len(p.in_contact) else [True] * ncontact
                        for p in pts], dtype=bool).reshape(len(pts), ncontact)
    return t, pos, euler, forces, contact


def _phase_times(plan, t, contact):
    t_end = plan.t_end if plan.t_end > 0 else float(t[-1])
    t_lo, t_td = plan.t_liftoff, plan.t_touchdown
    if not (0 < t_lo < t_td) and contact.size:
        flight = np.flatnonzero(~contact.any(axis=1))
        if flight.size:
            t_lo = float(t[flight[0]])
            later = np.flatnonzero(contact.any(axis=1) & (t > t_lo))
            t_td = float(t[later[0]]) if later.size else t_end
    return float(t_lo), float(t_td), float(t_end)


def _result_dict(msg):
    out = {}
    for name in RESULT_FIELDS:
        value = getattr(msg, name)
        out[name] = value if isinstance(value, (bool, str)) else float(value)
    return out


def cut_short_line(report):
    """The one line that says a bag was cut short and what was read of it."""
    rec = report["recovered"]
    return (f"{report['bag']} was cut short ({report['cut_short_reason']}): analysed the "
            f"{rec['messages']} messages on disk"
            + (f", {rec['dropped_bytes']} bytes of an unfinished chunk dropped"
               if rec["dropped_bytes"] else "")
            + f"; `srb-jump bag recover {report['bag']}` repairs the bag in place")


def analyze_jump(bag_path, plan_id=None):
    """Read a bag and compare one planned jump with what happened: a `Jump`.

    The plan is `plan_id`, else the one the last /jump_result names, else the last plan. A bag
    cut short is analysed up to its last complete chunk (see the module doc).
    """
    data, counts, path, cut = _read(bag_path, TOPICS)
    try:
        jump = _compare(data, counts, path, plan_id)
    except BagError as exc:
        if cut is None:
            raise
        raise BagError(f"{exc} (the bag was cut short: {cut['reason']}; "
                       f"{cut['messages']} messages on disk)") from None
    jump.report.update(cut_short=cut is not None,
                       cut_short_reason=cut["reason"] if cut else None, recovered=cut)
    return jump


def _compare(data, counts, path, plan_id):
    plan_receive, plan = _choose_plan(data[PLAN_TOPIC], data[RESULT_TOPIC], plan_id)
    odom = data[ODOM_TOPIC]
    if not odom:
        raise BagError(f"bag has no odometry: no message on {ODOM_TOPIC} (the achieved motion "
                       f"comes from it; record it together with {PLAN_TOPIC})")
    base = _TimeBase(odom)
    warnings = []

    # Achieved motion.
    ot = np.array([base.of_msg(n, m) for n, m in odom])
    order = np.argsort(ot, kind="stable")
    msgs = [odom[i][1] for i in order]
    ot = ot[order]
    opos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                     for m in msgs])
    q = np.array([[m.pose.pose.orientation.w, m.pose.pose.orientation.x,
                   m.pose.pose.orientation.y, m.pose.pose.orientation.z] for m in msgs])
    if np.all(q == 0):
        q[:, 0] = 1.0
    achieved_from = ODOM_TOPIC
    com = _com_track(data.get(TF_TOPIC, ())) if base.stamped else None
    if com is not None:
        stamps = np.array([_stamp(m) for m in msgs])
        opos = np.stack([np.interp(stamps, com[0], com[1][:, i]) for i in range(3)], axis=1)
        achieved_from = f"{TF_TOPIC} odom -> {COM_FRAME}"
    _, opitch, oyaw = quat_to_euler_zyx(q).T

    # Plan.
    pt, ppos, peuler, pforce, pcontact = _plan_series(plan)
    t_lo, t_td, t_end = _phase_times(plan, pt, pcontact)

    statuses = sorted(((base.of_msg(n, m), m) for n, m in data[STATUS_TOPIC]),
                      key=lambda x: x[0])
    triggers = sorted(base.of_log(n) for n, _ in data[TRIGGER_TOPIC])
    if base.restarted:
        warnings.append(f"{ODOM_TOPIC} stamps go back in time (a reset?): receive times used")
    results = [(base.of_msg(n, m), m) for n, m in data[RESULT_TOPIC]
               if m.plan_id == plan.plan_id]
    t0, source = _jump_start(plan.plan_id, base.of_log(plan_receive), statuses, triggers,
                             float(ot[0]), warnings,
                             result_time=results[-1][0] if results else None)
    if not (ot[0] <= t0 <= ot[-1]) or ot[-1] < t0 + t_end:
        warnings.append(f"{ODOM_TOPIC} covers {ot[0]:.3f}..{ot[-1]:.3f} s, the jump "
                        f"{t0:.3f}..{t0 + t_end:.3f} s: part of it is not recorded")

    def at(t, series):
        return np.array([np.interp(t, ot, series[:, i]) for i in range(series.shape[1])])

    start = at(t0, opos)
    yaw0 = float(np.interp(t0, ot, np.unwrap(oyaw)))
    window = (ot >= t0) & (ot <= t0 + t_end)
    if not window.any():
        raise BagError(f"no {ODOM_TOPIC} sample during the jump ({t0:.3f}..{t0 + t_end:.3f} s "
                       f"on {base.name})")
    rel_t = ot - t0
    o_disp = _heading_frame(opos[:, :2] - start[:2], yaw0)
    p_disp = _heading_frame(ppos[:, :2] - ppos[0, :2], float(peuler[0, 2]))

    # Touchdown as measured: first contact again after a sample with every contact in the air.
    measured = {}
    flight_time = None
    td_measured = None
    cf = sorted(((base.of_msg(n, m), m) for n, m in data[FORCES_TOPIC]), key=lambda x: x[0])
    if cf:
        ct = np.array([t for t, _ in cf])
        names = list(cf[-1][1].contact_names)
        in_contact = np.array([list(m.in_contact) if len(m.in_contact) == len(names)
                               else [True] * len(names) for _, m in cf], dtype=bool)
        cforce = np.array([[_vec(f) for f in m.forces] if len(m.forces) == len(names)
                           else np.zeros((len(names), 3)) for _, m in cf])
        cwin = (ct >= t0) & (ct <= t0 + t_end)
        for i, name in enumerate(names):
            if cwin.any():
                f = cforce[cwin, i]
                measured[name] = {"z": float(f[:, 2].max()),
                                  "norm": float(np.linalg.norm(f, axis=1).max())}
        search = (ct >= t0) & (ct <= t0 + t_end + 1.0)
        air = np.flatnonzero(search & ~in_contact.any(axis=1))
        if air.size:
            back = np.flatnonzero(search & in_contact.any(axis=1) & (ct > ct[air[0]]))
            if back.size:
                td_measured = float(ct[back[0]] - t0)
                flight_time = td_measured - float(ct[air[0]] - t0)
    else:
        ct, names, cforce = np.zeros(0), [], np.zeros((0, 0, 3))
    td_achieved = td_measured if td_measured is not None else t_td
    landing = (np.array([np.interp(td_achieved, rel_t, o_disp[:, i]) for i in range(2)])
               - np.array([np.interp(t_td, pt, p_disp[:, i]) for i in range(2)]))
    o_end = np.array([np.interp(t_end, rel_t, o_disp[:, i]) for i in range(2)])

    planned_peak = {name: {"z": float(pforce[:, i, 2].max()),
                           "norm": float(np.linalg.norm(pforce[:, i], axis=1).max())}
                    for i, name in enumerate(plan.contact_names)}
    planned_rise = float(ppos[:, 2].max() - ppos[0, 2])
    achieved_rise = float(opos[window, 2].max() - start[2])

    report = {
        "bag": str(path),
        "topics": counts,
        "plan_id": plan.plan_id,
        "robot": plan.robot,
        "jump_type": plan.jump_type,
        "requested": {"height": plan.height, "forward": plan.forward, "lateral": plan.lateral,
                      "yaw": plan.yaw},
        "solver": {"name": plan.solver, "formulation": plan.formulation,
                   "status": plan.solver_status, "success": bool(plan.solver_success),
                   "iterations": int(plan.iterations), "solve_time": plan.solve_time},
        "alignment": {"source": source, "t0": float(t0), "time_base": base.name},
        "achieved_from": achieved_from,
        "planned": {
            "start_z": float(ppos[0, 2]),
            "rise": planned_rise,
            "forward": float(p_disp[-1, 0]),
            "lateral": float(p_disp[-1, 1]),
            "max_abs_pitch": float(np.abs(peuler[:, 1]).max()),
            "t_liftoff": t_lo, "t_touchdown": t_td, "t_end": t_end,
            "flight_time": t_td - t_lo,
            "peak_force": planned_peak,
        },
        "achieved": {
            "start_z": float(start[2]),
            "rise": achieved_rise,
            "forward": float(o_end[0]),
            "lateral": float(o_end[1]),
            "max_abs_pitch": float(np.abs(opitch[window]).max()),
            "t_touchdown": td_measured,
            "flight_time": flight_time,
            "peak_force": measured or None,
        },
        "rise_error": achieved_rise - planned_rise,
        "landing_error": float(np.hypot(*landing)),
        "result": _result_dict(results[-1][1]) if results else None,
        "warnings": warnings,
    }
    series = {
        "plan_t": pt, "plan_rise": ppos[:, 2] - ppos[0, 2], "plan_forward": p_disp[:, 0],
        "plan_pitch": peuler[:, 1], "plan_force": pforce, "plan_names": list(plan.contact_names),
        "odom_t": rel_t, "odom_rise": opos[:, 2] - start[2], "odom_forward": o_disp[:, 0],
        "odom_pitch": opitch, "force_t": ct - t0, "force": cforce, "force_names": names,
    }
    return Jump(report=report, series=series)


def analyze(bag_path, plan_id=None, plot_path=None):
    """Analyse the jump in a bag; return the report dict (and write a PNG to `plot_path`)."""
    jump = analyze_jump(bag_path, plan_id)
    if plot_path is not None:
        plot(jump, plot_path)
    return jump.report


def plot(jump, path):
    """Planned vs achieved: CoM rise, forward motion, pitch, normal force per contact."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, s = jump.report, jump.series
    lo = -0.3
    hi = r["planned"]["t_end"] + 0.5
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    panels = [
        (axes[0, 0], "plan_rise", "odom_rise", "CoM height above start [m]"),
        (axes[0, 1], "plan_forward", "odom_forward", "forward displacement [m]"),
        (axes[1, 0], "plan_pitch", "odom_pitch", "pitch [rad]"),
    ]
    keep = (s["odom_t"] >= lo) & (s["odom_t"] <= hi)
    for ax, planned, achieved, label in panels:
        ax.plot(s["plan_t"], s[planned], "o-", ms=3, label="planned")
        ax.plot(s["odom_t"][keep], s[achieved][keep], "-", label="achieved (/odom)")
        ax.set_ylabel(label)
    ax = axes[1, 1]
    for i, name in enumerate(s["plan_names"]):
        ax.step(s["plan_t"], s["plan_force"][:, i, 2], where="pre", label=f"{name} planned")
    if len(s["force_t"]):
        fkeep = (s["force_t"] >= lo) & (s["force_t"] <= hi)
        for i, name in enumerate(s["force_names"]):
            ax.plot(s["force_t"][fkeep], s["force"][fkeep, i, 2], "--", label=f"{name} measured")
    ax.set_ylabel("normal force [N]")
    for ax in axes.flat:
        for t in (r["planned"]["t_liftoff"], r["planned"]["t_touchdown"]):
            ax.axvline(t, color="0.6", lw=0.8, ls=":")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_xlim(lo, hi)
    for ax in axes[1]:
        ax.set_xlabel("time since jump start [s]")
    fig.suptitle(f"plan {r['plan_id']} ({r['jump_type'] or 'jump'}): planned rise "
                 f"{r['planned']['rise']:.3f} m, achieved {r['achieved']['rise']:.3f} m\n"
                 f"start: {r['alignment']['source']}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def _num(value, fmt="{:.4f}"):
    return "-" if value is None else fmt.format(value)


def format_report(report):
    """The report as the text `srb-jump analyze` prints."""
    p, a = report["planned"], report["achieved"]
    req, sol = report["requested"], report["solver"]
    lines = [f"bag: {report['bag']}"]
    if report.get("cut_short"):
        lines.append(f"cut short: {cut_short_line(report)}")
    lines += [
        "topics: " + ", ".join(f"{t} {n}" for t, n in sorted(report["topics"].items())),
        f"plan: {report['plan_id']} (robot {report['robot']}, {report['jump_type'] or 'jump'}: "
        f"height {req['height']:.3f} m, forward {req['forward']:.3f} m, "
        f"lateral {req['lateral']:.3f} m, yaw {req['yaw']:.3f} rad)",
        f"solver: {sol['name'] or '-'}/{sol['formulation'] or '-'} {sol['status'] or '-'} "
        f"success={sol['success']} iterations={sol['iterations']} "
        f"solve_time={sol['solve_time']:.3f} s",
        f"aligned at: {report['alignment']['source']} (t0 = {report['alignment']['t0']:.3f} s, "
        f"{report['alignment']['time_base']})",
        f"{'':26}{'planned':>10}{'achieved':>10}   (achieved: {ODOM_TOPIC}, {FORCES_TOPIC})",
        f"{'start z [m]':26}{p['start_z']:10.4f}{a['start_z']:10.4f}",
        f"{'rise [m]':26}{p['rise']:10.4f}{a['rise']:10.4f}",
        f"{'forward [m]':26}{p['forward']:10.4f}{a['forward']:10.4f}",
        f"{'lateral [m]':26}{p['lateral']:10.4f}{a['lateral']:10.4f}",
        f"{'max |pitch| [rad]':26}{p['max_abs_pitch']:10.4f}{a['max_abs_pitch']:10.4f}",
        f"{'touchdown [s]':26}{p['t_touchdown']:10.4f}{_num(a['t_touchdown']):>10}",
        f"{'flight time [s]':26}{p['flight_time']:10.4f}{_num(a['flight_time']):>10}",
    ]
    measured = a["peak_force"] or {}
    for name, f in p["peak_force"].items():
        m = measured.get(name)
        lines.append(f"{'peak Fz ' + name + ' [N]':26}{f['z']:10.2f}"
                     f"{_num(m and m['z'], '{:.2f}'):>10}")
    lines.append(f"rise error: {report['rise_error']:+.4f} m   "
                 f"landing error: {report['landing_error']:.4f} m")
    res = report["result"]
    if res is None:
        lines.append("JumpResult: none in bag for this plan")
    else:
        lines.append("JumpResult: " + " ".join(
            f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}" for k, v in res.items()))
    for w in report["warnings"]:
        lines.append(f"warning: {w}")
    return "\n".join(lines)
