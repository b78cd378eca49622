"""A small analytic jump plan in the `srb_jump_plan/1` JSON form, for tests and benchmarks.

Both helpers return the plan as its file holds it (a JSON object): tests change fields of it
and write it out; `srb_jump_planner.plan.load_plan` turns it into a JumpPlan. Benchmarks import
this module with test/ on sys.path.

Push with constant CoM acceleration (forces pointing at the CoM, wheels rolling under it),
ballistic flight, and a landing phase with constant deceleration. Forward distance and a yaw
turn are optional. It follows the plan contract exactly; it is no substitute for the NLP.
"""

import warnings

import numpy as np

from srb_jump_planner.robot import load_robot
from srb_jump_planner.rotation import rot_z


def reference_plan(height=0.10, forward=0.0, yaw=0.0, stand_height=0.18, dt=0.005,
                   stroke=0.06, robot="wheel_biped", plan_id=None):
    """The plan's JSON object: CoM apex `height` above the stand height, `forward` metres on.

    Push: the CoM rises by `stroke` at constant acceleration; the take-off speed carries it the
    rest of the way to the apex; touchdown at the take-off height; landing decelerates over the
    same stroke. The yaw turn is spun up during the push and kept in flight.
    """
    rob = load_robot(robot)
    m = rob.mass
    g = rob.g
    inertia = rob.inertia_matrix
    if not 0.0 < stroke < height:
        raise ValueError(f"reference_plan: stroke {stroke} m must lie in (0, height={height})")
    vz = np.sqrt(2 * g * (height - stroke))
    t_push = 2 * stroke / vz
    landing = t_push
    t_flight = 2 * vz / g
    az = vz / t_push
    n_push = int(round(t_push / dt))
    n_flight = int(round(t_flight / dt))
    n_land = int(round(landing / dt))
    n = n_push + n_flight + n_land
    t = np.arange(n + 1) * dt

    def integrate(ax, awz):
        """Forward acceleration and yaw acceleration ramp up from 0 during the push."""
        pos = np.zeros((n + 1, 3))
        vel = np.zeros((n + 1, 3))
        eul = np.zeros((n + 1, 3))
        om = np.zeros((n + 1, 3))
        acc = np.zeros((n, 3))
        omd = np.zeros((n, 3))
        pos[0] = [0, 0, stand_height]
        for k in range(1, n + 1):
            if k <= n_push:
                ramp = 2.0 * k / n_push
                a, wd = np.array([ax * ramp, 0, az]), awz * ramp
            elif k <= n_push + n_flight:
                a, wd = np.array([0, 0, -g]), 0.0
            else:
                v_td = vel[n_push + n_flight]
                a = -v_td / (n_land * dt)
                wd = -om[n_push + n_flight, 2] / (n_land * dt)
            acc[k - 1] = a
            omd[k - 1] = [0, 0, wd]
            vel[k] = vel[k - 1] + dt * a
            pos[k] = pos[k - 1] + dt * vel[k]
            om[k] = om[k - 1] + dt * np.array([0, 0, wd])
            eul[k] = eul[k - 1] + dt * om[k]
        return pos, vel, eul, om, acc, omd

    # Both end values are linear in the accelerations: scale a unit run to the request.
    unit = integrate(1.0, 1.0)
    ax = forward / unit[0][-1, 0] if forward else 0.0
    awz = yaw / unit[2][-1, 2] if yaw else 0.0
    pos, vel, eul, om, acc, omd = integrate(ax, awz)
    grav = np.array([0, 0, -g])
    c = rob.n_contacts
    forces = np.zeros((n, c, 3))
    feet = np.zeros((n, c, 3))
    contact = np.zeros((n, c), dtype=bool)
    phase = np.zeros(n, dtype=int)
    for k in range(n):
        phase[k] = 0 if k < n_push else (1 if k < n_push + n_flight else 2)
        p = pos[k + 1]
        psi = eul[k + 1, 2]
        rz = rot_z(psi)
        if phase[k] == 1:
            for i, cdef in enumerate(rob.contacts):
                feet[k, i] = p + rz @ np.array([cdef.nominal[0], cdef.nominal[1], -p[2]])
                feet[k, i, 2] = 0.0
            continue
        contact[k] = True
        total = m * (acc[k] - grav)
        # Lean: the feet sit where the force line through the CoM meets the ground.
        lean = -p[2] * total[:2] / total[2]
        tau_z = inertia[2, 2] * omd[k, 2]
        half = 0.15
        for i, cdef in enumerate(rob.contacts):
            side = np.sign(cdef.nominal[1])
            feet[k, i, :2] = p[:2] + lean + rz[:2, :2] @ np.array([0.0, cdef.nominal[1]])
            # tau_z = sum (r x f)_z ; differential force along the heading.
            diff = -side * tau_z / (2 * half)
            forces[k, i] = total / 2 + diff * rz[:, 0]
    # In flight a contact point is where the leg touches down.
    feet[n_push:n_push + n_flight] = feet[n_push + n_flight]
    t_td = (n_push + n_flight) * dt
    return {
        "format": "srb_jump_plan/1",
        "plan_id": plan_id or f"ref_h{height:.3f}_x{forward:.3f}_y{yaw:.2f}",
        "robot": {"name": rob.name, "mass": m, "inertia": inertia.tolist(),
                  "contact_names": list(rob.contact_names), "friction": rob.friction},
        "gravity": [0.0, 0.0, -g],
        "dt": dt,
        "stand_height": stand_height,
        "t": t.tolist(),
        "position": pos.tolist(),
        "euler": eul.tolist(),
        "velocity": vel.tolist(),
        "omega": om.tolist(),
        "acceleration": acc.tolist(),
        "omega_dot": omd.tolist(),
        "forces": forces.tolist(),
        "in_contact": contact.tolist(),
        "foot_positions": feet.tolist(),
        "phase_index": phase.tolist(),
        "phases": [{"name": "push", "t_start": 0.0, "t_end": n_push * dt},
                   {"name": "flight", "t_start": n_push * dt, "t_end": t_td},
                   {"name": "landing", "t_start": t_td, "t_end": n * dt}],
        "solver": {"name": "analytic_reference"},
        "request": {"height": height, "forward": forward, "yaw": yaw,
                    "stand_height": stand_height},
    }


def planner_or_reference_plan(height=0.10, forward=0.0, yaw=0.0, stand_height=None,
                              robot="wheel_biped"):
    """(plan JSON object, source): the real planner's plan if it solves, else the reference.

    source names where the plan came from: "planner:<solver>" or "reference". The planner's
    configured solver is tried first, then IPOPT on the seed formulation; if the planner is
    not installed or fails both ways, a warning says so and the reference plan is returned.
    """
    try:
        from srb_jump_planner.planner import JumpPlanner
        from srb_jump_planner.planner_config import load_planner_config
    except ImportError as exc:
        warnings.warn(f"planner not importable ({exc}); using the reference plan", stacklevel=2)
        return reference_plan(height=height, forward=forward, yaw=yaw,
                              stand_height=stand_height or 0.18, robot=robot), "reference"
    robot_name, robot, config = robot, load_robot(robot), load_planner_config()
    kw = {"height": height, "forward": forward, "yaw": yaw}
    if stand_height is not None:
        kw["stand_height"] = stand_height
    errors = []
    for solver, formulation in ((None, None), ("ipopt", "seed")):
        try:
            planner = JumpPlanner(robot, config, solver=solver, formulation=formulation,
                                  build_default=False)
            plan = planner.solve(planner.create_spec(**kw)).to_dict()
            return plan, f"planner:{planner.solver_name}"
        except Exception as exc:  # noqa: BLE001 - any planner failure falls back
            errors.append(f"{solver or 'default'}: {exc}")
    warnings.warn(f"planner failed ({'; '.join(errors)}); using the reference plan",
                  stacklevel=2)
    return reference_plan(height=height, forward=forward, yaw=yaw,
                          stand_height=stand_height or robot.stand_height.default,
                          robot=robot_name), "reference"
