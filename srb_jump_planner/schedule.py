"""The jump's phases and its knot schedule: the one definition every layer reads.

A jump is three phases in this order: push (stance), flight (no contact) and landing (stance).
`Phase` names them once, with the index that plan files, messages and controllers use
(`phase_index` in srb_jump_plan/1, `JumpTrajectoryPoint.phase`), the lower-case name of plan
files (`phases[].name`) and whether the contacts are on the ground.

`Schedule` is how a jump spends its knots: a fixed number of knots per phase (the same for every
request of a robot, so one built NLP serves them all) and each phase's duration, whose time step
is duration / knots.
"""

import enum
from dataclasses import dataclass

import numpy as np


class Phase(enum.IntEnum):
    """A jump phase; its value is the phase index of plan files and messages."""

    PUSH = 0
    FLIGHT = 1
    LANDING = 2

    @property
    def label(self):
        """Name in plan files and reports: push | flight | landing."""
        return self.name.lower()

    @property
    def mode(self):
        """Name of the controller mode of the phase: PUSH | FLIGHT | LANDING."""
        return self.name

    @property
    def in_contact(self):
        """Whether the contacts are on the ground during the phase."""
        return self is not Phase.FLIGHT

    @classmethod
    def of_label(cls, label):
        """The phase called `label` (push, flight, landing); ValueError names the choices."""
        for phase in cls:
            if phase.label == label:
                return phase
        raise ValueError(f"phase {str(label)[:40]!r} is not one of {', '.join(PHASE_NAMES)}")


PHASES = tuple(Phase)
PHASE_NAMES = tuple(p.label for p in PHASES)


@dataclass(frozen=True)
class Schedule:
    """Knots and duration of each phase, in `Phase` order.

    knots: knots per phase [-] (the NLP's shape); durations: phase lengths [s]. A phase's
    time step is its duration over its knots [s].
    """

    knots: tuple
    durations: tuple

    def __post_init__(self):
        if len(self.knots) != len(PHASES) or len(self.durations) != len(PHASES):
            raise ValueError(f"schedule: expected one knot count and one duration per phase "
                             f"({', '.join(PHASE_NAMES)}), got {self.knots}, {self.durations}")

    def n(self, phase):
        """Knots of `phase` [-]."""
        return int(self.knots[phase])

    def duration(self, phase):
        """Length of `phase` [s]."""
        return float(self.durations[phase])

    def dt(self, phase):
        """Time step of the knots of `phase` [s]."""
        return self.durations[phase] / self.knots[phase]

    @property
    def steps(self):
        """Time step of each phase [s], in phase order."""
        return tuple(self.dt(p) for p in PHASES)

    @property
    def n_knots(self):
        """Total number of knots N."""
        return int(sum(self.knots))

    @property
    def shape(self):
        """Knot counts per phase: the NLP's shape."""
        return tuple(int(n) for n in self.knots)

    @property
    def takeoff_knot(self):
        """Last push knot (1-based knot index): the take-off."""
        return self.n(Phase.PUSH)

    def start(self, phase):
        """Time `phase` starts [s] (the sum of the durations before it)."""
        return float(sum(self.durations[:phase]))

    def phase_index(self):
        """Phase of each knot 1..N, shape (N,)."""
        return np.repeat([int(p) for p in PHASES], self.shape)
