"""The end of a jump: settling, and its result (a `sim_bridge.result.JumpResult`)."""

import math

import numpy as np

from sim_bridge.result import JumpResult
from srb_jump_planner.rotation import wrap_angle


def is_settled(truth, pitch_rate, settle):
    """Balanced again (ground truth): level in pitch, slow, not rotating in pitch."""
    v0, v1, v2 = truth.vcom.tolist()
    return (abs(truth.euler[1]) < settle.pitch and math.sqrt(v0 * v0 + v1 * v1) < settle.speed
            and abs(v2) < settle.speed and abs(pitch_rate) < settle.rate)


def evaluate(j, truth, final_com, fall_reason, cfg, control_rate_hz, perturb):
    """The JumpResult of the finished jump `j` (a JumpState).

    truth: ground truth now; final_com: true CoM now; fall_reason: "" unless it fell;
    cfg: the SimConfig (settle window, result tolerances).
    """
    plan = j.plan
    fell = fall_reason != ""
    # The plan's own apex (its metrics): what the planner reports is what is graded.
    planned_apex = plan.rise
    achieved = float(j.max_z - j.start_com[2])
    td_plan = j.origin + j.rz @ plan.knot_state(j.t_td_plan)[0]
    landing_error = (float(np.linalg.norm(j.td_com[:2] - td_plan[:2]))
                     if j.touchdown is not None else float("nan"))
    yaw_final = truth.euler[2]
    yaw_plan = plan.euler[-1, 2] + j.yaw0
    # signed, achieved minus planned (as in the JumpResult message)
    yaw_error = float(wrap_angle(yaw_final - yaw_plan))
    yaw_td_plan = plan.knot_state(j.t_td_plan)[1][2] + j.yaw0
    yaw_error_td = (float(wrap_angle(j.td_yaw - yaw_td_plan))
                    if j.touchdown is not None else float("nan"))
    z_to_plan = plan.knot_state(j.t_push_end)[0][2] + j.origin[2]
    planned_flight_rise = float(plan.position[0, 2] + planned_apex + j.origin[2] - z_to_plan)
    achieved_flight_rise = (float(j.max_z - j.liftoff_z) if j.liftoff is not None
                            else 0.0)
    settled = (not fell and j.settle_time is not None and j.touchdown is not None
               and j.settle_time - j.touchdown <= cfg.settle.window)
    apex_error = achieved - planned_apex  # [m], as in the JumpResult message
    apex_error_rel = apex_error / planned_apex if planned_apex > 1e-6 else 0.0
    qp = np.asarray(j.qp_us) if j.qp_us else np.zeros(1)
    planned_end = j.origin + j.rz @ plan.position[-1]
    # success: no fall, settled, apex and touchdown where the plan put them (config
    # `result`); `failed` names every criterion that was missed, with the bound.
    rc = cfg.result
    apex_tol = max(rc.apex_tolerance * abs(planned_apex), rc.apex_tolerance_min)
    failed = []
    if fell:
        failed.append(f"fell ({fall_reason})")
    elif not settled:
        failed.append(f"not settled within {cfg.settle.window:g} s of touchdown")
    if not abs(apex_error) <= apex_tol:
        failed.append(f"apex {achieved:.3f} m vs planned {planned_apex:.3f} m: off by "
                      f"{abs(apex_error):.3f} m, above {apex_tol:.3f} m "
                      f"(result.apex_tolerance {rc.apex_tolerance:.0%})")
    if not landing_error <= rc.landing_tolerance:
        failed.append("no touchdown" if j.touchdown is None else
                      f"touchdown {landing_error:.3f} m from the plan's, above "
                      f"{rc.landing_tolerance:.3f} m (result.landing_tolerance)")
    return JumpResult(
        plan_id=plan.plan_id,
        success=not failed,
        failed=tuple(failed),
        fell=bool(fell),
        fall_reason=fall_reason if fell else "",
        planned_apex=planned_apex,
        achieved_apex=achieved,
        apex_error=float(apex_error),
        apex_error_rel=float(apex_error_rel),
        landing_error=landing_error,
        final_position_error=float(np.linalg.norm(final_com[:2] - planned_end[:2])),
        planned_landing=tuple(float(x) for x in td_plan[:2]),
        achieved_landing=(tuple(float(x) for x in j.td_com[:2]) if j.touchdown is not None
                          else None),
        planned_yaw=float(plan.euler[-1, 2]),
        achieved_yaw=float(wrap_angle(yaw_final - j.yaw0)),
        yaw_error=yaw_error,
        yaw_error_touchdown=yaw_error_td,
        planned_flight_rise=planned_flight_rise,
        achieved_flight_rise=achieved_flight_rise,
        max_abs_pitch=float(j.max_pitch),
        max_abs_roll=float(j.max_roll),
        tracking_rms=float(np.sqrt(np.mean(j.err2))) if j.err2 else float("nan"),
        settled=bool(settled),
        settle_time_s=float(j.settle_time - j.touchdown) if settled else None,
        flight_time_s=(float(j.touchdown - j.liftoff)
                       if j.touchdown is not None and j.liftoff is not None else None),
        planned_flight_time_s=float(j.t_td_plan - j.t_push_end),
        jump_start_s=float(j.t0),
        control_rate_hz=float(control_rate_hz),
        qp_solve_us_median=float(np.median(qp)),
        qp_solve_us_max=float(np.max(qp)),
        qp_solves=len(j.qp_us),
        perturb=perturb,
        log=tuple(j.log),
        plan=plan,
    )
