"""The stance controller of a robot, chosen from its contact kinds.

A stance controller balances the standing robot, turns the force QP's contact forces into joint
torques while a plan's stance is tracked, and places the legs in flight:

- `WheelStance` (every contact a wheel): LQR balance on the wheels from the model's own
  linearisation, rolling contacts, wheels as reaction wheels in flight;
- `PointStance` (every contact a point foot): a PD wrench on the CoM and the base attitude
  distributed over the feet by the force QP, legs to the landing posture in flight.
"""

import abc


class StanceController(abc.ABC):
    """Interface; `sim` is the `Simulation` (model, config, measured state, references)."""

    def __init__(self, sim):
        self.sim = sim
        self.rm = sim.rm
        self.cfg = sim.cfg

    @abc.abstractmethod
    def balance(self, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """Joint torques (actuator order) that hold the stance at the commanded height.

        leg_kp, leg_kd: leg stiffness override (soft legs after a touchdown); pitch_ref: base
        pitch to hold [rad] (a pitched landing is brought back to level gradually).
        """

    @abc.abstractmethod
    def contact_torques(self, forces, points, ref):
        """Joint torques that apply `forces` (C x 3) at `points` while tracking `ref`."""

    @abc.abstractmethod
    def flight(self, jump, ref):
        """Joint torques in the air: legs to the landing posture of `jump`."""
