"""The stance controller of a robot, chosen from its contact kinds.

A stance controller balances the standing robot, turns the force QP's contact forces into joint
torques while a plan's stance is tracked, and places the legs in flight:

- `WheelStance` (every contact a wheel): LQR balance on the wheels from the model's own
  linearisation, rolling contacts, wheels as reaction wheels in flight;
- `PointStance` (every contact a point foot): a PD wrench on the CoM and the base attitude
  distributed over the feet by the force QP, legs to the landing posture in flight.

It is built on the run's `ControlContext` and reads each tick from a `Tick` (`context`).
"""

import abc


class StanceController(abc.ABC):
    """Interface; `ctx` is the run's `ControlContext`."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.rm = ctx.rm

    @abc.abstractmethod
    def balance(self, tick, leg_kp=None, leg_kd=None, height=None, pitch_ref=0.0):
        """`Command` (torques in actuator order, QP forces if any) holding the stance.

        height: overrides the set-point's; leg_kp, leg_kd: leg stiffness override (soft legs
        after a touchdown); pitch_ref: base pitch to hold [rad] (a pitched landing is brought
        back to level gradually).
        """

    @abc.abstractmethod
    def contact_torques(self, tick, forces, points, ref):
        """Joint torques that apply `forces` (C x 3) at `points` while tracking `ref`."""

    @abc.abstractmethod
    def flight(self, tick, ref):
        """Joint torques in the air: legs to the landing posture of `tick.jump`."""
