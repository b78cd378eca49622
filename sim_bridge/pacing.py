"""Pace a simulation to wall time and measure the achieved real-time factor.

The pacer keeps simulated time at `real_time_factor` x wall time from an anchor (a wall time and
the simulated time it corresponds to). A short lag - scheduling jitter up to `max_lag` seconds
of wall time - is caught up; after a longer stall, a change of the factor, or when the simulated
time jumps backwards (a reset), the pacer re-anchors at the present instead: it never runs
the simulation faster than requested to repay lost time, so the achieved factor stays at the
requested one after a reset or a stall.
"""

import time

MAX_FACTOR = 100.0


def check_factor(real_time_factor):
    """Return the factor as a float if it is in [0, MAX_FACTOR] (0 = as fast as possible)."""
    rtf = float(real_time_factor)
    if not 0.0 <= rtf <= MAX_FACTOR:
        raise ValueError(f"real_time_factor: {real_time_factor} outside [0, {MAX_FACTOR:g}] "
                         "(0 = as fast as possible)")
    return rtf


class WallClockPacer:
    """Keeps simulated time at `real_time_factor` x wall time (0 = as fast as possible).

    max_lag: wall seconds of lag that are caught up (jitter); a longer lag is a stall and is
    dropped by re-anchoring.
    """

    def __init__(self, sim_time, real_time_factor=1.0, clock=time.perf_counter, max_lag=0.05):
        self.rtf = check_factor(real_time_factor)
        self.clock = clock
        self.max_lag = float(max_lag)
        self.stalls = 0          # re-anchorings after a stall
        self.dropped = 0.0       # wall seconds of lag dropped by them
        self.measured = 0.0
        self.restart(sim_time)

    def restart(self, sim_time):
        """Re-anchor: `sim_time` is now (after a reset, a change of factor, or a stall)."""
        self.wall0, self.sim0 = self.clock(), float(sim_time)
        self._last = self.sim0
        self._window = (self.wall0, self.sim0)

    def set_rate(self, real_time_factor, sim_time):
        """Change the factor from now on (ValueError outside [0, MAX_FACTOR])."""
        self.rtf = check_factor(real_time_factor)
        self.wall0, self.sim0 = self.clock(), float(sim_time)
        self._last = self.sim0

    def wait_time(self, sim_time):
        """Seconds of wall time to wait before the next step (0: step now)."""
        if self.rtf == 0:
            return 0.0
        now = self.clock()
        back, self._last = sim_time < self._last, float(sim_time)
        if back:  # simulated time jumped back (a reset)
            self.wall0, self.sim0 = now, float(sim_time)
            return 0.0
        ahead = (sim_time - self.sim0) / self.rtf - (now - self.wall0)
        if -ahead > self.max_lag:
            self.stalls += 1
            self.dropped += -ahead
            self.wall0, self.sim0 = now, float(sim_time)
            return 0.0
        return max(0.0, ahead)

    def measure(self, sim_time):
        """Real-time factor since the previous call (sim seconds per wall second)."""
        now = self.clock()
        wall, sim = self._window
        if now > wall and sim_time >= sim:
            self.measured = (sim_time - sim) / (now - wall)
        self._window = (now, float(sim_time))
        return self.measured


class SimClock:
    """The published simulated time: never runs backwards across resets of the simulation.

    A reset restarts the simulation's own time (MuJoCo's) at 0; the published time continues
    from where it was, one control step later (`step`), as an offset accumulated over the resets.
    """

    def __init__(self, step):
        self.step = float(step)
        self.offset = 0.0

    def time(self, sim_time):
        """The published time [s] at the simulation's own time `sim_time`."""
        return self.offset + float(sim_time)

    def reset(self, before, after):
        """The simulation's time went from `before` to `after` (a reset)."""
        self.offset += float(before) + self.step - float(after)
