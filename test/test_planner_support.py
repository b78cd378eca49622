"""Shared, cached planners and plans for the planner tests, plus independent references.

Building an NLP takes about a second, so every test module asks this module for planners
and solved plans instead of building its own. No tests live here.
"""

import dataclasses
import functools
import shutil
import subprocess

import numpy as np

from srb_jump_planner.planner import JumpPlanner
from srb_jump_planner.planner_config import load_planner_config
from srb_jump_planner.robot import load_robot

# Requests shared by the tests (keyword arguments of JumpSpec.create).
DEFAULT = (("height", 0.10),)
FORWARD = (("height", 0.08), ("forward", 0.20))
TURN = (("height", 0.10), ("yaw", 1.57))
LOW_STAND = (("height", 0.10), ("stand_height", 0.16))


@functools.lru_cache(maxsize=None)
def robot():
    return load_robot("wheel_biped")


@functools.lru_cache(maxsize=None)
def point_robot():
    """The wheel biped with point feet: its contacts stay where they touch down."""
    r = robot()
    return dataclasses.replace(r, contacts=tuple(dataclasses.replace(c, kind="point")
                                                 for c in r.contacts))


ROBOTS = {"wheel": robot, "point": point_robot}


@functools.lru_cache(maxsize=None)
def config():
    return load_planner_config()


@functools.lru_cache(maxsize=None)
def planner(solver="fatrop", formulation="condensed", model="srb", contacts="wheel"):
    return JumpPlanner(ROBOTS[contacts](), config(), solver=solver, formulation=formulation,
                       model=model, build_default=False)


@functools.lru_cache(maxsize=None)
def plan(request=DEFAULT, solver="fatrop", formulation="condensed", model="srb",
         contacts="wheel"):
    p = planner(solver, formulation, model, contacts)
    return p.solve(p.create_spec(**dict(request)), warm_start=False)


def heading(p, k):
    """(cos ψ, sin ψ) rolling direction of knot k (1..N) of plan `p`: 0 in push, goal yaw after."""
    yaw = 0.0 if p.phase_index[k - 1] == 0 else p.request.yaw
    return np.array([np.cos(yaw), np.sin(yaw)])


def stance_steps(p, robot_=None):
    """(k, i, step, dt) for every contact i in stance at knots k-1 and k of the same phase.

    step is the (x, y, z) move of the contact point from knot k-1 to knot k (k = 1 starts from
    the push's nominal stance under the CoM at the origin, where the plan starts) and dt the
    knot's time step.
    """
    start = np.array([[c.nominal[0], c.nominal[1], 0.0]
                      for c in (robot_ or robot()).contacts])
    dt = np.diff(p.t)
    out = []
    for k in range(1, p.n_knots + 1):
        before = start if k == 1 else p.foot_positions[k - 2]
        same = k == 1 or p.phase_index[k - 1] == p.phase_index[k - 2]
        for i in range(p.n_contacts):
            if same and p.in_contact[k - 1, i] and (k == 1 or p.in_contact[k - 2, i]):
                out.append((k, i, p.foot_positions[k - 1, i] - before[i], dt[k - 1]))
    return out


def wheel_rolls(p, robot_=None):
    """(extent, path) of each wheel's roll in each stance phase of plan `p` [m].

    extent: the spread of its points along the heading (a wheel moves on that line), path:
    the summed length of its steps, from the stance's first point on.
    """
    out = []
    for phase in (0, 2):
        knots = np.flatnonzero(p.phase_index == phase) + 1
        h = heading(p, knots[0])
        for i in (robot_ or robot()).rolling_contacts:
            pts = p.foot_positions[knots - 1, i, :2]
            path = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
            out.append((float(np.ptp(pts @ h)), path))
    return out


# ---- independent numpy reference of the seed's Eqs (1)-(7) --------------------------------

def rot_zyx(a):
    """R = Rz(psi) Ry(theta) Rx(phi), written out independently of the package."""
    phi, theta, psi = a
    rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
    ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0],
                   [-np.sin(theta), 0, np.cos(theta)]])
    rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    return rz @ ry @ rx


def euler_rates(a, w):
    """ZYX Euler rates from the world angular velocity (inverse of w = T(a) a_dot)."""
    phi, theta, psi = a
    # World angular velocity of ZYX angles: w = psi_dot z + theta_dot Rz y + phi_dot Rz Ry x.
    t = np.column_stack([rot_zyx([0, theta, psi]) @ [1, 0, 0], rot_zyx([0, 0, psi]) @ [0, 1, 0],
                         [0, 0, 1]])
    return np.linalg.solve(t, w)


def seed_residuals(p, inertia_body, mass):
    """Max-abs residual of each of Eqs 1-7 over all knots of plan `p`."""
    g = np.asarray(p.gravity)
    # Each knot's own time step (the phases have their own dt), from the plan's knot times.
    steps = np.diff(p.t)
    # Eq 6: the seed's p(k) = p(k-1) + dt v(k), or with held forces the mean of v(k-1), v(k).
    v = np.asarray(p.velocity)
    moved = v[1:] if p.integration == "semi_implicit_euler" else 0.5 * (v[1:] + v[:-1])
    out = {k: 0.0 for k in ("eq1", "eq2", "eq3", "eq4", "eq5_7", "eq6")}
    for k in range(1, p.n_knots + 1):
        dt = steps[k - 1]
        f = p.forces[k - 1]
        acc, wd = p.acceleration[k - 1], p.omega_dot[k - 1]
        r_prev = rot_zyx(p.euler[k - 1])
        iw = r_prev @ inertia_body @ r_prev.T
        w_prev = p.omega[k - 1]
        # r_i(k) = contact point of knot k (a wheel's moves along the ground) - CoM.
        moment = sum(np.cross(p.foot_positions[k - 1, i] - p.position[k], f[i])
                     for i in range(f.shape[0]))
        res = {
            "eq1": acc - (f.sum(axis=0) / mass + g),
            "eq2": iw @ wd + np.cross(w_prev, iw @ w_prev) - moment,
            "eq3": p.velocity[k] - p.velocity[k - 1] - dt * acc,
            "eq4": p.omega[k] - p.omega[k - 1] - dt * wd,
            "eq5_7": p.euler[k] - p.euler[k - 1] - dt * euler_rates(p.euler[k], p.omega[k]),
            "eq6": p.position[k] - p.position[k - 1] - dt * moved[k - 1],
        }
        for name, r in res.items():
            out[name] = max(out[name], float(np.abs(r).max()))
    return out


def run_c_program(source, folder):
    """Compile `source` (C99, every warning an error) in `folder` and run it: its stdout.

    The headers it includes are expected in `folder`. A machine without gcc fails the test.
    """
    import pytest

    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.fail("gcc is required to check the exported C header")
    main, exe = folder / "main.c", folder / "main"
    main.write_text(source)
    build = subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                            "-o", str(exe), str(main)], capture_output=True, text=True,
                           cwd=folder)
    assert build.returncode == 0, build.stderr
    return subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
