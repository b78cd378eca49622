"""Headless jump execution: stand, arm, trigger, jump, land, settle; media output.

`run_jump(plan, perturb=..., ...)` returns the jump's `JumpResult` (sim_bridge.result; its
file is `srb_jump_result/1`). `write_plot` and `write_video` turn a run into a figure and an
MP4 (offscreen rendering through Mesa, frames piped to ffmpeg).
"""

import os
import time

import numpy as np

from sim_bridge.config import load_sim_config
from sim_bridge.media import VideoWriter  # noqa: F401 - re-exported for the CLI
from sim_bridge.model import Perturbation
from sim_bridge.result import JumpResult
from sim_bridge.simulation import Mode, Simulation
from srb_jump_planner.plan import load_plan


def run_jump(plan, perturb=None, stand_time=1.0, settle_time=2.0, config=None,
             frame_callback=None, frame_rate=30.0, keep_log=True, robot=None):
    """Simulate one jump of `plan` (a JumpPlan or a plan file) and return its JumpResult.

    robot: the robot to run it on (name, folder or RobotConfig); default: the plan's robot.

    stand_time: balancing time before the trigger [s] (the perturbation's tilt is applied at
    the start). settle_time: time after the landing phase that is still simulated [s].
    frame_callback(sim) is called at `frame_rate` (for video). keep_log: record the jump's
    log (`JumpResult.log`, for plots).
    """
    if isinstance(perturb, str) or perturb is None:
        perturb = Perturbation.parse(perturb or "")
    wall0 = time.perf_counter()
    # A file is read under the simulator's size limit, not the plan format's (a plan object
    # has no file: the config is not read for it).
    max_bytes = (load_sim_config(config).plan_gate.max_file_bytes
                 if isinstance(plan, (str, os.PathLike)) else None)
    plan_data = load_plan(plan, max_file_bytes=max_bytes)
    sim = Simulation(stand_height=plan_data.stand_height, perturb=perturb, config=config,
                     robot=robot or plan_data.robot_name)
    sim.log_enabled = keep_log
    plan_data = sim.arm(plan_data)
    frame_dt = 1.0 / frame_rate
    next_frame = [0.0]

    def advance(seconds):
        n = int(round(seconds * sim.control_rate_hz))
        for _ in range(n):
            sim.step()
            if frame_callback is not None and sim.time >= next_frame[0]:
                frame_callback(sim)
                next_frame[0] += frame_dt
            if sim.results or sim.mode == Mode.FALLEN:
                if sim.jump is None:
                    return True
        return False

    advance(stand_time)
    t_trigger = sim.time
    pre_fall = sim.mode == Mode.FALLEN
    if not pre_fall:
        sim.trigger()
        # The jump ends (result emitted) after landing + settling or a fall.
        limit = plan_data.duration + sim.cfg.settle.window + 1.0
        t_end = sim.time + limit
        while not sim.results and sim.time < t_end:
            advance(0.05)
    if sim.results:
        result = sim.results.popleft()
    else:
        result = JumpResult(plan_id=plan_data.plan_id, success=False,
                            fell=sim.mode == Mode.FALLEN,
                            fall_reason=sim.fall_reason or "no result before the time limit",
                            control_rate_hz=float(sim.control_rate_hz), plan=plan_data)
    if not result.fell and settle_time > 0:
        advance(settle_time)
        if sim.mode == Mode.FALLEN:
            result = result.with_(fell=True, success=False, fall_reason=sim.fall_reason)
    wall = time.perf_counter() - wall0
    return result.with_(sim_time_s=float(sim.time), wall_time_s=float(wall),
                        real_time_factor=float(sim.time / wall) if wall > 0 else float("inf"),
                        trigger_time_s=float(t_trigger), final_mode=sim.mode.value,
                        log=result.log if keep_log else ())


def write_result(result, path):
    """Write the result JSON (srb_jump_result/1)."""
    result.save_json(path)


def write_plot(result, path):
    """Planned vs achieved CoM height, forward motion, pitch, and normal forces (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim_bridge.simulation import Simulation as _S

    log = result.log
    if not log:
        raise ValueError("plot: the run recorded no jump log")
    cols = {name: i for i, name in enumerate(_S.LOG_COLUMNS)}
    arr = np.array([[row[i] for i in range(len(row)) if i != 1] for row in log], dtype=float)
    idx = {name: (i if i < 1 else i - 1) for name, i in cols.items() if name != "mode"}
    t = arr[:, idx["t"]]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    z0 = arr[0, idx["com_z"]]
    axes[0].plot(t, arr[:, idx["ref_z"]] - z0, "--", label="planned")
    axes[0].plot(t, arr[:, idx["com_z"]] - z0, label="achieved")
    axes[0].set_ylabel("CoM rise [m]")
    x0, y0 = arr[0, idx["com_x"]], arr[0, idx["com_y"]]
    fwd_ref = np.hypot(arr[:, idx["ref_x"]] - x0, arr[:, idx["ref_y"]] - y0)
    fwd = np.hypot(arr[:, idx["com_x"]] - x0, arr[:, idx["com_y"]] - y0)
    axes[1].plot(t, fwd_ref, "--", label="planned")
    axes[1].plot(t, fwd, label="achieved")
    axes[1].set_ylabel("horizontal travel [m]")
    axes[2].plot(t, np.degrees(arr[:, idx["ref_pitch"]]), "--", label="planned pitch")
    axes[2].plot(t, np.degrees(arr[:, idx["pitch"]]), label="pitch")
    axes[2].plot(t, np.degrees(arr[:, idx["ref_yaw"]]), ":", label="planned yaw")
    axes[2].plot(t, np.degrees(arr[:, idx["yaw"]]), label="yaw")
    axes[2].set_ylabel("angle [deg]")
    axes[3].plot(t, arr[:, idx["ref_fz_total"]], "--", label="planned Fz")
    axes[3].plot(t, arr[:, idx["fz_total"]], label="Fz")
    axes[3].plot(t, arr[:, idx["ref_fx_total"]], ":", label="planned Fx")
    axes[3].plot(t, arr[:, idx["fx_total"]], label="Fx")
    axes[3].set_ylabel("total force [N]")
    axes[3].set_xlabel("time since trigger [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    fig.suptitle(f"{result.plan_id}: apex {result.achieved_apex or 0:.3f} m "
                 f"(planned {result.planned_apex or 0:.3f} m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
