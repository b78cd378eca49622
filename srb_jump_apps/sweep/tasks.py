"""One case of a sweep: plan the request, simulate the plan headless, return one flat row.

This is the only module of the sweep that touches the planner and the simulator. A worker
process (of the pool or of Ray) keeps one `JumpPlanner` per robot and planner config between
cases, so the NLP is built once per worker, not once per case.

Row fields (JSON types; None where a value does not exist, e.g. after a failed plan):

    case_id, index, cell, sample   the case (see cases.Case)
    robot, height, forward, lateral, yaw, stand_height    the request [m, rad]
    perturb_mass, perturb_friction, perturb_tilt, perturb_noise, perturb_seed, perturb_text
    run_stand_time_s, run_settle_time_s   the run's balancing time before the trigger and
                                          simulated time after the jump [s]
    plan_status      "ok" | "infeasible" | "invalid" | "solver_failed" | "timeout" | "error"
    plan_error       the planner's message when the plan failed
    plan_id, solver, fallback_from, solver_status, iterations, solve_time_s, setup_time_s
    plan_rise, plan_flight_time, plan_peak_force, plan_max_abs_pitch, plan_max_abs_roll,
    plan_max_force_step            from the plan's metrics [m, s, N, rad, rad, N]
    sim_status       "ok" | "error" (the simulator raised, e.g. the plan gate refused the
                     plan) | None (not simulated)
    sim_error        the simulator's message
    every field of the run's JumpResult as its srb_jump_result/1 file has it (success,
    failed, fell, fall_reason, planned_apex, achieved_apex, apex_error, apex_error_rel,
    landing_error, ..., perturb, sim_time_s, wall_time_s, real_time_factor, ...), its
    `format` as result_format
    success          the case succeeded: planned, simulated, and the result's success
    failure          one line: why the case failed ("" when it succeeded)
    reproduce        the command that reproduces the case (failed cases; "" otherwise)
    worker_pid, worker_rss_mb, started_at, finished_at [s since the epoch], case_wall_s
"""

import gc
import os
import time

_PLANNERS = {}   # (robot, planner config) -> JumpPlanner, kept for the worker's life
# A simulation leaves reference cycles (tens of kB of model buffers each) that only a full
# collection frees, and full collections are rare: a worker grew by ~0.15 MB per case. One
# every GC_EVERY cases costs ~20 ms / GC_EVERY per case and keeps the worker's memory flat;
# glibc's malloc_trim then hands the freed heap back, so that the resident set a row reports
# is what the worker holds (without it, pool workers wandered 20-30 MB above that).
GC_EVERY = 10
_cases_run = [0]
_LIBC = None   # the C library for malloc_trim, loaded on first use (False: there is none)

# The planner's refusals and failures, by error type name, as a row's plan_status.
_PLAN_STATUS = {"InfeasibleError": "infeasible", "SpecError": "invalid", "SolverError":
                "solver_failed", "ConfigError": "invalid"}


def _planner(robot, planner_config):
    """The worker's planner for this robot and config (built on first use)."""
    key = (robot, planner_config)
    if key not in _PLANNERS:
        from srb_jump_planner.planner import JumpPlanner
        from srb_jump_planner.planner_config import load_planner_config
        from srb_jump_planner.robot import load_robot

        config = load_planner_config(planner_config)
        # As `srb-jump plan` builds it, so that the reproduction command plans the same NLP.
        _PLANNERS[key] = JumpPlanner(load_robot(robot), config, build_default=False)
    return _PLANNERS[key]


def run_case(case):
    """Plan and simulate one `cases.Case`; returns its row (see the module docstring).

    A plan the planner refuses or fails and a run the simulator refuses are rows, not errors:
    they are the case's outcome. Anything else (a broken install) raises.
    """
    from srb_jump_planner.errors import InfeasibleError, SolverError, SpecError

    started = time.time()
    t0 = time.perf_counter()
    row = head(case)
    planner = _planner(case.robot, case.planner_config)
    plan = None
    try:
        spec = planner.create_spec(**case.request)
        # Cold start: every case is planned as `srb-jump plan` plans it, whatever ran before.
        plan = planner.solve(spec, warm_start=False)
    except (InfeasibleError, SpecError, SolverError) as exc:
        status = _PLAN_STATUS[type(exc).__name__]
        if isinstance(exc, SolverError):
            status = "timeout" if exc.timeout else status
            row.update(solver_status=exc.status, iterations=exc.iterations)
        row.update(plan_status=status, plan_error=str(exc))
    if plan is not None:
        s, m = plan.solver, plan.metrics
        row.update(plan_status="ok", plan_id=plan.plan_id, solver=s.name,
                   fallback_from=s.fallback_from, solver_status=str(s.status),
                   iterations=s.iterations, solve_time_s=s.solve_time_s,
                   setup_time_s=s.setup_time_s, plan_rise=m.rise,
                   plan_flight_time=m.flight_time, plan_peak_force=m.peak_force,
                   plan_max_abs_pitch=m.max_abs_pitch, plan_max_abs_roll=m.max_abs_roll,
                   plan_max_force_step=m.max_force_step)
        if case.plans_dir:
            plan.save_json(os.path.join(case.plans_dir, f"{case.case_id}.json"), indent=None)
        # The planner's robot (loaded once per worker) runs it: no compilation per case.
        row.update(simulate(case, plan, robot=planner.robot))
    row["success"] = bool(row["plan_status"] == "ok" and row.get("sim_status") == "ok"
                          and row.get("success"))
    row["failure"] = "" if row["success"] else failure_text(row)
    row["reproduce"] = "" if row["success"] else case.reproduce()
    _cases_run[0] += 1
    if _cases_run[0] % GC_EVERY == 0:
        gc.collect()
        _trim_heap()
    row.update(worker_pid=os.getpid(), worker_rss_mb=rss_mb(), started_at=started,
               finished_at=time.time(), case_wall_s=time.perf_counter() - t0)
    return row


def simulate(case, plan, robot=None):
    """Run the plan (a JumpPlan) headless with the case's perturbation; the row's fields.

    robot: the case's robot as loaded (a RobotConfig; default: load `case.robot`).
    The row holds the result's fields as its file has them (srb_jump_result/1), with the
    file's `format` as result_format.
    """
    from sim_bridge.runner import run_jump

    try:
        result = run_jump(plan, perturb=case.perturb_text, stand_time=case.stand_time,
                          settle_time=case.settle_time, config=case.sim_config,
                          keep_log=False, robot=robot or case.robot).to_dict()
    except Exception as exc:  # noqa: BLE001 - the case's outcome (e.g. a refused plan)
        return {"sim_status": "error", "sim_error": f"{type(exc).__name__}: {exc}",
                "success": False}
    result["result_format"] = result.pop("format", None)
    return dict(result, sim_status="ok", sim_error=None)


def head(case):
    """The fields of a row that the case alone decides."""
    q, p = case.request, case.perturb
    return {"case_id": case.case_id, "index": case.index, "cell": case.cell,
            "sample": case.sample, "robot": case.robot, "height": q["height"],
            "forward": q["forward"], "lateral": q["lateral"], "yaw": q["yaw"],
            "stand_height": q["stand_height"], "perturb_mass": p["mass"],
            "perturb_friction": p["friction"], "perturb_tilt": p["tilt"],
            "perturb_noise": p["noise"], "perturb_seed": p["seed"],
            "perturb_text": case.perturb_text, "run_stand_time_s": case.stand_time,
            "run_settle_time_s": case.settle_time, "plan_status": None, "plan_error": None,
            "plan_id": None, "solver": None, "fallback_from": None, "solver_status": None,
            "iterations": None, "solve_time_s": None, "setup_time_s": None,
            "sim_status": None, "sim_error": None}


def failure_text(row):
    """Why a case failed, in one line."""
    if row["plan_status"] != "ok":
        return f"plan {row['plan_status']}: {row.get('plan_error') or ''}".strip()
    if row.get("sim_status") != "ok":
        return f"simulation error: {row.get('sim_error') or ''}".strip()
    return "; ".join(row.get("failed") or []) or "the result reports no success"


def check_requests(robot, planner_config, requests):
    """Validate requests against the robot and config before a sweep starts.

    Returns (robot name, the robot's default stand height [m]); raises ValueError that names
    the request field for a request outside the allowed ranges (SpecError). A request beyond
    the robot's capability (InfeasibleError) is not an input error: it becomes a failed row.
    """
    from srb_jump_planner.errors import InfeasibleError
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot
    from srb_jump_planner.spec import JumpSpec

    config = load_planner_config(planner_config)
    model = load_robot(robot)
    for request in requests:
        try:
            JumpSpec.create(model, config, **request)
        except InfeasibleError:
            continue
    return model.name, float(model.stand_height.default)


def robot_defaults(robot, planner_config):
    """(robot name or path as the planner YAML gives it, that robot's stand height default)."""
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot

    config = load_planner_config(planner_config)
    name = config.robot if robot is None else robot
    return name, float(load_robot(name).stand_height.default)


def config_digests(robot, planner_config, sim_config):
    """Digests of the loaded robot, planner and simulator configs (to refuse a mixed resume)."""
    import hashlib

    from sim_bridge.config import load_sim_config
    from srb_jump_planner.planner_config import load_planner_config
    from srb_jump_planner.robot import load_robot

    def digest(obj):
        return hashlib.sha256(repr(obj).encode()).hexdigest()[:16]

    planner = load_planner_config(planner_config)
    return {"robot": digest(load_robot(robot)),
            "planner": digest(_without_source(planner)),
            "sim": digest(load_sim_config(sim_config))}


def _without_source(config):
    """The planner config without its `source` path (the same file read from elsewhere)."""
    try:
        return config.with_(source="")
    except (TypeError, ValueError):
        return config


def _trim_heap():
    """Return freed heap pages to the OS (glibc; elsewhere nothing to do)."""
    global _LIBC
    if _LIBC is None:
        import ctypes
        import ctypes.util

        try:
            _LIBC = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            _LIBC.malloc_trim.argtypes = [ctypes.c_size_t]
        except (OSError, AttributeError):
            _LIBC = False
    if _LIBC:
        _LIBC.malloc_trim(0)


def rss_mb():
    """Resident memory of this process [MB] (from /proc; the peak where /proc is missing)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
