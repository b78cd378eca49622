"""Pace a simulation to wall time and measure the achieved real-time factor."""

import time


class WallClockPacer:
    """Keeps simulated time at `real_time_factor` x wall time (0 = as fast as possible)."""

    def __init__(self, sim_time, real_time_factor=1.0, clock=time.perf_counter):
        if real_time_factor < 0:
            raise ValueError(f"real_time_factor: {real_time_factor} must be >= 0 "
                             "(0 = as fast as possible)")
        self.rtf = float(real_time_factor)
        self.clock = clock
        self.wall0, self.sim0 = clock(), float(sim_time)
        self._window = (self.wall0, self.sim0)
        self.measured = 0.0

    def wait_time(self, sim_time):
        """Seconds of wall time to wait before the next step (0: step now)."""
        if self.rtf == 0:
            return 0.0
        ahead = (sim_time - self.sim0) / self.rtf - (self.clock() - self.wall0)
        return max(0.0, ahead)

    def restart(self, sim_time):
        """Re-anchor after simulated time jumped (a reset)."""
        self.wall0, self.sim0 = self.clock(), float(sim_time)
        self._window = (self.wall0, self.sim0)

    def measure(self, sim_time):
        """Real-time factor since the previous call (sim seconds per wall second)."""
        now = self.clock()
        wall, sim = self._window
        if now > wall:
            self.measured = (sim_time - sim) / (now - wall)
        self._window = (now, float(sim_time))
        return self.measured
