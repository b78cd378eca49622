"""What the frame tree needs from a simulation each tick, as arrays (no ROS).

`FrameSource` ties a URDF (`srb_jump_planner.urdf.UrdfTree`; the generated one or the robot
folder's own) to the MuJoCo model by joint name: per tick it gives the floating base's pose
(odom -> the URDF's root link: the model's free root body), the position of every moving URDF
joint, and the URDF joints that move but have no motor (joint states carry every moving joint).
The index arrays are built once; a tick only gathers numbers.
"""

import numpy as np

from srb_jump_planner.urdf import mjcf_joint_name, root_body


class FrameSource:
    """A simulation's base pose and URDF joint positions; see the module docstring."""

    def __init__(self, sim, tree):
        model = sim.model
        self.sim, self.tree = sim, tree
        index = {mjcf_joint_name(model, j): j for j in range(model.njnt)}
        #: URDF joints the MuJoCo model does not have: shown at position 0
        self.missing = [name for name in tree.moving_names if name not in index]
        # qpos index per moving joint; a missing one reads the 0 appended to qpos
        self._qpos = np.array([model.jnt_qposadr[index[n]] if n in index else model.nq
                               for n in tree.moving_names], dtype=int)
        self._padded = np.zeros(model.nq + 1)
        self.root = root_body(model)
        # A free root's pose is its joint's qpos (current after mj_step, unlike xpos, which
        # is computed before the step integrates); a fixed root's is its xpos/xquat.
        first = int(model.body_jntadr[self.root])
        self._free = int(model.jnt_qposadr[first]) if model.body_jntnum[self.root] > 0 \
            and model.jnt_type[first] == 0 else None
        actuated = set(sim.joint_names)
        extra = [n for n in tree.moving_names if n in index and n not in actuated]
        #: moving joints without a motor, after the actuated ones on /joint_states
        self.extra_names = extra
        self.extra_qpos = np.array([model.jnt_qposadr[index[n]] for n in extra], dtype=int)
        self.extra_dof = np.array([model.jnt_dofadr[index[n]] for n in extra], dtype=int)

    def base(self):
        """Root body position (world) and quaternion (w, x, y, z)."""
        d = self.sim.data
        if self._free is None:
            return d.xpos[self.root], d.xquat[self.root]
        return d.qpos[self._free:self._free + 3], d.qpos[self._free + 3:self._free + 7]

    def com(self):
        """The whole robot's CoM (world): the root subtree's, as computed for the last step."""
        return self.sim.data.subtree_com[self.root]

    def joint_positions(self):
        """Positions of the URDF's moving joints, in `tree.moving_names` order."""
        padded = self._padded
        padded[:-1] = self.sim.data.qpos
        return padded[self._qpos]
