"""The wall-clock pacer of sim_node, on a fake clock."""

import pytest

from sim_bridge.pacing import WallClockPacer


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_waits_while_the_simulation_is_ahead():
    clock = FakeClock()
    pacer = WallClockPacer(0.0, 1.0, clock=clock)
    assert pacer.wait_time(0.0) == 0.0
    assert pacer.wait_time(0.010) == pytest.approx(0.010)
    clock.now += 0.004
    assert pacer.wait_time(0.010) == pytest.approx(0.006)
    clock.now += 0.050  # behind: step at once, never a negative wait
    assert pacer.wait_time(0.010) == 0.0


def test_faster_than_real_time_and_unpaced():
    clock = FakeClock()
    assert WallClockPacer(0.0, 2.0, clock=clock).wait_time(0.010) == pytest.approx(0.005)
    assert WallClockPacer(0.0, 0.0, clock=clock).wait_time(1e6) == 0.0
    with pytest.raises(ValueError, match="real_time_factor"):
        WallClockPacer(0.0, -1.0)


def test_measures_the_real_time_factor_and_restarts_after_a_reset():
    clock = FakeClock()
    pacer = WallClockPacer(5.0, 1.0, clock=clock)
    clock.now += 2.0
    assert pacer.measure(6.0) == pytest.approx(0.5)
    clock.now += 1.0
    assert pacer.measure(8.0) == pytest.approx(2.0)
    pacer.restart(0.0)
    assert pacer.wait_time(0.02) == pytest.approx(0.02)
