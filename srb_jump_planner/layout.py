"""Named slices of flat vectors: one object packs and unpacks symbols and numbers.

A Layout is an ordered list of (name, size) blocks. `layout.slice("vel")` gives the slice of
that block, `layout.split(v)` a dict of blocks, `layout.join(**blocks)` the flat vector. Works
with numpy arrays and casadi symbols alike, so the NLP and the result reader never disagree
on where a quantity sits.
"""

from collections import OrderedDict

import casadi as ca
import numpy as np


class Layout:
    """Ordered named blocks of a flat vector."""

    def __init__(self, name, blocks):
        """Create from an iterable of (block name, size) pairs."""
        self.name = name
        self._slices = OrderedDict()
        start = 0
        for block, size in blocks:
            if block in self._slices:
                raise ValueError(f"{name}: duplicate block '{block}'")
            self._slices[block] = slice(start, start + int(size))
            start += int(size)
        self.size = start

    def __contains__(self, block):
        """Whether the layout has a block of that name."""
        return block in self._slices

    def __repr__(self):
        """Show blocks and sizes."""
        parts = ", ".join(f"{k}:{s.stop - s.start}" for k, s in self._slices.items())
        return f"Layout({self.name}: {parts})"

    @property
    def names(self):
        """Block names in order."""
        return tuple(self._slices)

    def slice(self, block):
        """The slice of `block` within the flat vector."""
        return self._slices[block]

    def split(self, vec):
        """Dict block -> sub-vector (numpy view or casadi expression)."""
        return {k: vec[s] for k, s in self._slices.items()}

    def join(self, **blocks):
        """Flat vector from blocks (missing blocks are zero); numpy or casadi by input type."""
        unknown = set(blocks) - set(self._slices)
        if unknown:
            raise KeyError(f"{self.name}: unknown blocks {sorted(unknown)}")
        symbolic = any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in blocks.values())
        parts = []
        for k, s in self._slices.items():
            n = s.stop - s.start
            v = blocks.get(k)
            if symbolic:
                parts.append(ca.SX.zeros(n) if v is None else ca.reshape(v, n, 1))
            else:
                parts.append(np.zeros(n) if v is None else np.ravel(np.asarray(v, float)))
        return ca.vertcat(*parts) if symbolic else np.concatenate(parts)

    def stack(self, rows, **blocks):
        """Numeric (rows, size) matrix: one packed vector per row; blocks are (rows, n) arrays.

        Missing blocks are zero. Vectorised counterpart of `join` for whole trajectories.
        """
        unknown = set(blocks) - set(self._slices)
        if unknown:
            raise KeyError(f"{self.name}: unknown blocks {sorted(unknown)}")
        out = np.zeros((rows, self.size))
        for k, v in blocks.items():
            out[:, self._slices[k]] = np.asarray(v, float).reshape(rows, -1)
        return out

    def sym(self, label):
        """Fresh SX column of this layout's size."""
        return ca.SX.sym(label, self.size)


def knot_layout(n_contacts, attitude=True, n_rolling=0):
    """The seed's per-knot decision vector [Xdd, Xd, X, F] (24 values for two contacts).

    Xdd = [p̈, ω̇], Xd = [ṗ, ω], X = [p, α]; without attitude only the translational parts.
    Rolling contacts (wheels) add how far each has rolled along the heading, one value per
    wheel after F; with point feet only the vector is exactly the seed's.
    """
    if attitude:
        blocks = [("acc", 3), ("omega_dot", 3), ("vel", 3), ("omega", 3), ("pos", 3),
                  ("euler", 3), ("force", 3 * n_contacts)]
    else:
        blocks = [("acc", 3), ("vel", 3), ("pos", 3), ("force", 3 * n_contacts)]
    if n_rolling:
        blocks.append(("wheels", n_rolling))
    return Layout("seed_knot" if attitude else "seed_knot_xyz", blocks)


def state_layout(attitude=True, n_rolling=0):
    """State of the condensed form: [p, α, ṗ, ω] (or [p, ṗ] without attitude).

    Rolling contacts add how far each has rolled along the stance heading from the stance's
    reference point (kept unchanged in the air).
    """
    blocks = ([("pos", 3), ("euler", 3), ("vel", 3), ("omega", 3)] if attitude
              else [("pos", 3), ("vel", 3)])
    if n_rolling:
        blocks.append(("wheels", n_rolling))
    return Layout("state" if attitude else "state_xyz", blocks)


def control_layout(n_contacts, attitude=True, n_rolling=0, n_touchdown=0):
    """Control of the condensed form: contact forces and (with attitude) α̇.

    α̇ is a control because Eq 7 is implicit in the knot-k state: with it, α(k), ω(k) and ω̇(k)
    are explicit (Eq 5 solved for ω), and a stage row ties them to the moment balance (Eq 2),
    so x(k) = f(x(k-1), u) stays explicit. Wheels rolling over the stage add their rolling
    speed along the heading; wheels touching down at the end of the stage add where along the
    landing heading they touch down.
    """
    blocks = [("force", 3 * n_contacts)]
    if attitude:
        blocks += [("euler_rate", 3)]
    if n_rolling:
        blocks.append(("roll_speed", n_rolling))
    if n_touchdown:
        blocks.append(("touchdown", n_touchdown))
    return Layout("control" if attitude else "control_xyz", blocks)


def kinodynamic_state_layout(n_free_wheels, axle, n_joints):
    """State of the kinodynamic form: [p, α, ṗ, ω], the wheels' ground points, joint angles.

    axle: the wheels whose legs cannot move them sideways share one axle, held by its ground
    point (x, y, world; the mean of its wheels') under the body's lateral axis. Every other
    wheel has its own ground point (x, y). Both roll along the body's heading, so their paths
    curve in a turn. n_joints: the knot's joint angles of every leg in contact order
    (`kinematics.joint_spans`), in the state only where a stage needs them (a leg in the air,
    whose speed is costed; 0: none).
    """
    blocks = [("pos", 3), ("euler", 3), ("vel", 3), ("omega", 3)]
    if axle:
        blocks.append(("axle_point", 2))
    if n_free_wheels:
        blocks.append(("wheel_points", 2 * n_free_wheels))
    if n_joints:
        blocks.append(("joints", n_joints))
    return Layout("kinodynamic_state", blocks)


def kinodynamic_control_layout(n_contacts, n_rolling, n_touchdown, axle_mode, n_joints):
    """Control of the kinodynamic form: the condensed control plus the joint angles.

    euler_next: the attitude α of the stage's end knot instead of α̇, so that the rotation of
    that knot, which the legs' rows read, depends on three controls only.

    The axle (axle_mode "roll" | "touchdown" | "carried" | None: no axle) and the other wheels
    rolling over the stage add their rolling speed; touching down at its end they add where
    on the ground they touch down ((x, y) step from where they left it). joints: the joint
    angles of the stage's end knot, where its forces act (in stance the legs' kinematics fix
    them, so they cost fatrop no state).
    """
    blocks = [("force", 3 * n_contacts), ("euler_next", 3)]
    if axle_mode == "roll":
        blocks.append(("axle_speed", 1))
    elif axle_mode == "touchdown":
        blocks.append(("axle_touchdown", 2))
    if n_rolling:
        blocks.append(("roll_speed", n_rolling))
    if n_touchdown:
        blocks.append(("touchdown", 2 * n_touchdown))
    blocks.append(("joints", n_joints))
    return Layout("kinodynamic_control", blocks)


def knot_param_layout(n_contacts):
    """Per-knot parameters: time step, contact points, wheel heading, tracking reference.

    feet: the fixed points of point feet; for wheels the stance's reference point (where the
    push starts, where the landing ends) from which they roll along the heading.
    """
    return Layout("knot_param", [("dt", 1), ("feet", 3 * n_contacts), ("heading", 2),
                                 ("ref_pos", 3),
                                 ("ref_euler", 3), ("ref_vel", 3), ("ref_omega", 3),
                                 ("ref_acc", 3), ("ref_omega_dot", 3)])


WEIGHT_BLOCKS = ("position", "euler", "velocity", "omega", "acceleration", "omega_dot", "force")


def global_param_layout(n_joints=0):
    """Parameters shared by all knots: initial state, goal, take-off state, weights.

    The weight blocks are read when a transcription is built with weights as parameters.
    n_joints: the kinodynamic form's initial joint angles (init_joints, after the weights).
    """
    return Layout("global_param", [("init_pos", 3), ("init_euler", 3),
                                   ("init_vel", 3), ("init_omega", 3), ("goal_pos", 3),
                                   ("goal_euler", 3), ("takeoff_z", 1),
                                   ("takeoff_vz", 1)]
                  + [(f"w_{name}", 3) for name in WEIGHT_BLOCKS]
                  + ([("init_joints", n_joints)] if n_joints else []))
