"""State estimation: what the controller measures (with sensor noise) and the ground truth."""

import math
import operator
from dataclasses import dataclass

import numpy as np

from sim_bridge.control import kernels


@dataclass
class Measurement:
    """Robot state as the controller sees it (world frame unless noted)."""

    qpos: np.ndarray
    qvel: np.ndarray
    com: np.ndarray         # whole-robot CoM [m]
    vcom: np.ndarray        # its velocity [m/s]
    angmom: np.ndarray      # centroidal angular momentum [kg m^2/s]
    euler: np.ndarray       # base ZYX angles [rad]
    omega: np.ndarray       # base angular velocity [rad/s]
    rot: np.ndarray         # base rotation, body -> world

    @property
    def pitch_rate(self):
        """Angular velocity about the base's y axis [rad/s]."""
        return float(self.omega @ self.rot[:, 1])

    @property
    def heading(self):
        """Unit vector of the base's yaw in the ground plane (3,)."""
        yaw = float(self.euler[2])
        return np.array([math.cos(yaw), math.sin(yaw), 0.0])


@dataclass
class Truth:
    """Ground truth for the evaluation (results, settling, falls)."""

    com: np.ndarray
    vcom: np.ndarray
    euler: np.ndarray
    omega: np.ndarray


class NormalStream:
    """The standard normals of a generator in their order, drawn a block at a time.

    `take(n)` gives the next n: the same numbers as `rng.standard_normal(n)` would, call after
    call (the generator's normals are a plain sequence), for one generator call per
    `block` numbers. Every draw of this generator's normals must come through here.
    """

    def __init__(self, rng, block=4096):
        self.rng, self.block = rng, block
        self._buf = np.zeros(0)
        self._pos = 0

    def take(self, n):
        """The next n standard normals (a view: use them before the next call)."""
        pos = self._pos
        if pos + n > len(self._buf):
            self._buf = np.concatenate([self._buf[pos:],
                                        self.rng.standard_normal(max(self.block, n))])
            pos = 0
        self._pos = pos + n
        return self._buf[pos:pos + n]


class Estimator:
    """Reads MuJoCo's state; adds noise scaled by `noise` (1.0 = a realistic IMU/encoder)."""

    def __init__(self, robot_model, noise, rng):
        self.rm = robot_model
        self.noise = noise
        self.rng = rng
        # the generator's normals, for whoever draws from it (Simulation's weighing too)
        self.normals = NormalStream(rng)
        n = len(robot_model.joint_qpos)
        # One draw per tick of every noise term, in the order they were drawn one by one
        # (the same numbers: the generator's normals are a plain sequence), each scaled by its
        # standard deviation: angular momentum, base rate, base velocity, joint positions,
        # joint velocities, base attitude, CoM, CoM velocity.
        sizes = (3, 3, 3, n, n, 3, 3, 3)
        sigma = (0.01 * noise * 0.1, 0.01 * noise, 0.005 * noise, 0.0005 * noise,
                 0.01 * noise, 0.002 * noise, 0.001 * noise, 0.005 * noise)
        # normal(0, s) is s times the standard normal: the same numbers, drawn in one call.
        self._sigma = np.repeat(sigma, sizes)
        self._no_noise = np.zeros(0)
        model = robot_model.model
        fields, self._size = kernels.estimate_layout(model.nq, model.nv)
        self._fields = operator.itemgetter(*fields.values())   # the views of one output
        self._n_noise = len(self._sigma)
        self._data = self._model = None
        self._joint_qpos_i = np.asarray(robot_model.joint_qpos, dtype=np.int64)
        self._joint_dof_i = np.asarray(robot_model.joint_dof, dtype=np.int64)
        # Two outputs, used in turn, with their (Measurement, Truth) made once: a tick's
        # objects stay as they are through the next tick.
        self._outputs = []
        for _ in range(2):
            out = np.zeros(self._size)
            (qpos, qvel, com, vcom, angmom, euler, omega, rot, t_com, t_vcom, t_euler,
             t_omega) = self._fields(out)
            self._outputs.append((out, (
                Measurement(qpos=qpos, qvel=qvel, com=com, vcom=vcom, angmom=angmom,
                            euler=euler, omega=omega, rot=rot.reshape(3, 3)),
                Truth(com=t_com, vcom=t_vcom, euler=t_euler, omega=t_omega))))
        self._turn = 0

    def update(self, model, data):
        """(Measurement, Truth) of the current state.

        Their arrays are overwritten by the update after the next one (two sets, in turn):
        copy what is kept for longer.
        """
        if data is not self._data or model is not self._model:
            # MuJoCo's arrays of this state: views that stay valid as long as `data` lives.
            b = self.rm.base_body
            self._data, self._model = data, model
            self._addr = (model._address, data._address)
            self._views = (data.qpos, data.qvel, data.subtree_com[b], data.subtree_linvel[b],
                           data.subtree_angmom[b], data.xmat[b])
        z = self._no_noise
        sigma = self._no_noise
        if self.noise > 0:
            z = self.normals.take(self._n_noise)   # scaled by sigma in place by the kernel
            sigma = self._sigma
        self._turn ^= 1
        out, pair = self._outputs[self._turn]
        # mj_subtreeVel, then copies of the state, the noise added, angles and rates into
        # one array, whose views are the fields.
        kernels.estimate_state(*self._addr, out, *self._views, z, sigma,
                               self._joint_qpos_i, self._joint_dof_i)
        return pair
