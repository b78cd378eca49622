"""The wall-clock pacer and the published simulated clock of sim_node, on a fake clock."""

import pytest

from sim_bridge.pacing import SimClock, WallClockPacer

DT = 0.001  # [s] control step of the simulation


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class FakeLoop:
    """sim_node's loop on a fake clock: sleep while the pacer asks for more than 2 ms, else step.

    A step costs `cost` wall seconds (the physics can run 1/cost times faster than real time).
    """

    def __init__(self, pacer, clock, cost=0.0004):
        self.pacer, self.clock, self.cost = pacer, clock, cost
        self.sim = 0.0

    def run(self, wall_seconds):
        """Run for `wall_seconds`; returns the simulated time that passed."""
        start, end = self.sim, self.clock.now + wall_seconds
        while self.clock.now < end:
            wait = self.pacer.wait_time(self.sim)
            if wait > 0.002:
                self.clock.now += min(wait - 0.001, end - self.clock.now)
                continue
            self.sim += DT
            self.clock.now += self.cost
        return self.sim - start


def test_waits_while_the_simulation_is_ahead():
    clock = FakeClock()
    pacer = WallClockPacer(0.0, 1.0, clock=clock)
    assert pacer.wait_time(0.0) == 0.0
    assert pacer.wait_time(0.010) == pytest.approx(0.010)
    clock.now += 0.004
    assert pacer.wait_time(0.010) == pytest.approx(0.006)
    clock.now += 0.010  # a little behind (jitter): step at once, never a negative wait
    assert pacer.wait_time(0.010) == 0.0
    assert pacer.stalls == 0


def test_faster_than_real_time_and_unpaced():
    clock = FakeClock()
    assert WallClockPacer(0.0, 2.0, clock=clock).wait_time(0.010) == pytest.approx(0.005)
    assert WallClockPacer(0.0, 0.0, clock=clock).wait_time(1e6) == 0.0
    for bad in (-1.0, 100.5):
        with pytest.raises(ValueError, match=r"real_time_factor.*\[0, 100\]"):
            WallClockPacer(0.0, bad)


def test_measures_the_real_time_factor_and_restarts_after_a_reset():
    clock = FakeClock()
    pacer = WallClockPacer(5.0, 1.0, clock=clock)
    clock.now += 2.0
    assert pacer.measure(6.0) == pytest.approx(0.5)
    clock.now += 1.0
    assert pacer.measure(8.0) == pytest.approx(2.0)
    pacer.restart(0.0)
    assert pacer.wait_time(0.02) == pytest.approx(0.02)


@pytest.mark.parametrize("rtf", [1.0, 0.5, 2.0])
def test_the_loop_runs_at_the_requested_factor(rtf):
    clock = FakeClock()
    loop = FakeLoop(WallClockPacer(0.0, rtf, clock=clock), clock)
    assert loop.run(2.0) == pytest.approx(2.0 * rtf, rel=0.01)


def test_after_a_stall_the_simulation_does_not_race_to_catch_up():
    clock = FakeClock()
    pacer = WallClockPacer(0.0, 1.0, clock=clock)
    loop = FakeLoop(pacer, clock)  # the physics could run 2.5x faster than real time
    loop.run(1.0)
    clock.now += 0.8  # the loop stalls for 0.8 s (a long callback, the machine busy)
    for _ in range(20):  # every 0.1 s window after the stall runs at the requested factor
        assert loop.run(0.1) == pytest.approx(0.1, rel=0.05)
    assert pacer.stalls == 1 and pacer.dropped == pytest.approx(0.8, abs=0.01)


def test_jitter_below_max_lag_is_caught_up():
    clock = FakeClock()
    pacer = WallClockPacer(0.0, 1.0, clock=clock, max_lag=0.05)
    loop = FakeLoop(pacer, clock)
    loop.run(1.0)
    for _ in range(10):  # 10 hiccups of 30 ms within 2 s: no time lost
        clock.now += 0.030
        loop.run(0.17)
    # (the loop steps when less than 2 ms ahead, so it runs up to 3 ms ahead)
    assert loop.sim == pytest.approx(3.0, abs=0.004) and pacer.stalls == 0


@pytest.mark.parametrize("node_restarts", [True, False])
def test_after_a_reset_the_factor_stays_the_requested_one(node_restarts):
    clock = FakeClock()
    pacer = WallClockPacer(0.0, 1.0, clock=clock)
    loop = FakeLoop(pacer, clock)
    loop.run(3.0)
    clock.now += 0.2  # the reset itself takes a while
    if node_restarts:  # sim_node: the published clock moves on one step, the pacer restarts
        loop.sim += DT
        pacer.restart(loop.sim)
    else:  # a driver that hands the pacer the simulation's own time, back at 0
        loop.sim = 0.0
    assert pacer.wait_time(loop.sim) == 0.0
    for _ in range(20):
        assert loop.run(0.1) == pytest.approx(0.1, rel=0.05)
    assert pacer.stalls == 0


def test_a_new_factor_applies_at_once():
    clock = FakeClock()
    pacer = WallClockPacer(0.0, 1.0, clock=clock)
    loop = FakeLoop(pacer, clock)
    loop.run(1.0)
    pacer.set_rate(0.5, loop.sim)
    assert pacer.wait_time(loop.sim + 0.010) == pytest.approx(0.020)
    assert loop.run(1.0) == pytest.approx(0.5, rel=0.01)
    pacer.set_rate(0.0, loop.sim)  # as fast as possible: 1 / cost
    assert loop.run(1.0) == pytest.approx(2.5, rel=0.01)
    with pytest.raises(ValueError, match="real_time_factor"):
        pacer.set_rate(-0.1, loop.sim)
    assert pacer.rtf == 0.0


def test_published_time_never_runs_backwards_across_resets():
    clock = SimClock(DT)
    published, own = [], 0.0
    for run_length in (2.5, 0.0, 1.2, 0.3):  # a reset right after a reset included
        for _ in range(int(round(run_length / DT))):
            own += DT
            published.append(clock.time(own))
        before, own = own, 0.0  # reset: the simulation's own time restarts at 0
        clock.reset(before, own)
        published.append(clock.time(own))
    steps = [b - a for a, b in zip(published, published[1:])]
    assert min(steps) == pytest.approx(DT) and max(steps) == pytest.approx(DT)
    assert published[-1] == pytest.approx(4.0 + 4 * DT)
