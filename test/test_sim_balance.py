"""Standing balance, stand-height changes, fall detection and reset (real simulations)."""

import numpy as np
import pytest

from sim_bridge.simulation import Mode, SimStatus, Simulation


@pytest.mark.parametrize("height", [0.16, 0.18, 0.20])
def test_stands_ten_seconds_with_pitch_within_2_degrees(height):
    sim = Simulation(stand_height=height, perturb="noise=1.0,tilt=0.03,seed=2")
    worst = 0.0
    for _ in range(10000):
        sim.step()
        if sim.time > 1.0:
            worst = max(worst, abs(sim.true_euler[1]))
    assert sim.mode == Mode.STANDING
    assert worst < np.radians(2.0)
    com, vel = sim.com_state()
    assert com[2] == pytest.approx(height, abs=0.005)
    assert np.linalg.norm(com[:2]) < 0.05
    assert np.linalg.norm(vel) < 0.05


def test_stand_height_command_is_reached_and_range_checked():
    sim = Simulation(stand_height=0.18)
    sim.step_for(0.5)
    sim.set_stand_height(0.22)
    sim.step_for(2.0)
    assert sim.com_state()[0][2] == pytest.approx(0.22, abs=0.005)
    assert sim.mode == Mode.STANDING
    with pytest.raises(ValueError, match="stand height"):
        sim.set_stand_height(0.40)


def test_push_over_is_detected_as_fallen_and_reset_recovers():
    sim = Simulation(stand_height=0.18)
    sim.step_for(0.5)
    # A hard sideways shove: the wheels cannot catch a roll.
    sim.data.xfrc_applied[sim.rm.base_body] = [0, 150.0, 0, 0, 0, 0]
    sim.step_for(0.3)
    sim.data.xfrc_applied[:] = 0
    sim.step_for(1.5)
    assert sim.mode == Mode.FALLEN
    assert sim.fall_reason
    assert np.allclose(sim.joint_efforts(), 0.0)
    sim.reset()
    assert sim.mode == Mode.STANDING
    sim.step_for(1.0)
    assert sim.mode == Mode.STANDING
    assert abs(sim.true_euler[1]) < np.radians(2.0)


def test_accessors_for_a_node():
    sim = Simulation()
    sim.step_for(0.2)
    pos, quat = sim.base_pose()
    lin, ang = sim.base_twist()
    assert pos.shape == (3,) and quat.shape == (4,) and lin.shape == (3,) and ang.shape == (3,)
    assert sim.joint_names == ["left_hip", "left_knee", "left_wheel", "right_hip", "right_knee",
                               "right_wheel"]
    assert sim.joint_positions().shape == (6,) and sim.joint_velocities().shape == (6,)
    forces = sim.contact_forces()
    assert set(forces) == {"left_wheel", "right_wheel"}
    total = forces["left_wheel"][2] + forces["right_wheel"][2]
    assert total == pytest.approx(12.0 * 9.81, rel=0.05)
    status = sim.status()
    assert isinstance(status, SimStatus)
    assert (status.mode, status.plan_id, status.time) == (Mode.STANDING, "", sim.time)
    assert status.stand_height == pytest.approx(0.18)
    assert sim.control_rate_hz == pytest.approx(1000.0)
    assert sim.trigger() is False  # nothing armed


@pytest.mark.parametrize("height", [0.15, 0.18, 0.24])
def test_lqr_from_the_linearised_model_is_stabilising(height):
    sim = Simulation(stand_height=height)
    gains = sim.stance.gains(height)
    # discrete closed loop of the linearisation (leg PD folded in): spectral radius below 1
    assert gains["eig"] < 1.0
    k = gains["K"]
    assert k.shape == (2, 2 * sim.model.nv)
    # both wheels push the same way against a forward pitch, opposite ways against yaw
    pitch, yaw = 4, 5
    assert np.sign(k[0, pitch]) == np.sign(k[1, pitch]) != 0
    assert np.sign(k[0, yaw]) == -np.sign(k[1, yaw]) != 0


def test_sensor_noise_reaches_the_controller_not_the_evaluation():
    sim = Simulation(perturb="noise=1.0,seed=5")
    sim.step_for(0.2)
    assert not np.allclose(sim.meas.qvel, sim.data.qvel)
    assert not np.allclose(sim.meas.euler, sim.true_euler)
    # the evaluation uses the true state (taken at the start of the last tick)
    assert np.allclose(sim.truth.com, sim.data.subtree_com[sim.rm.base_body], atol=1e-4)
    quiet = Simulation()
    quiet.step_for(0.2)
    assert np.array_equal(quiet.meas.euler, quiet.true_euler)
    assert np.array_equal(quiet.meas.com, quiet.truth.com)
