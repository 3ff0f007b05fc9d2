"""The hybrid law against an ideal position-servoed arm (the command is where the arm goes)."""

import dataclasses

import numpy as np
import pytest

from belt_common.kinematics import Kinematics
from hybrid_controller.control_law import ControlGains, HybridControlLaw, Payload, Reference

DT = 0.002


@pytest.fixture(scope='module')
def kinematics():
    return Kinematics()


def make_law(kinematics, **changes):
    law = HybridControlLaw(kinematics, dataclasses.replace(ControlGains(), **changes), DT)
    law.reset(kinematics.config.home)
    return law


def tool_wrench_for(law, q, base_force):
    """The sensor reading (tool frame) of an external force given in the base frame."""
    base_R_tool = law.kinematics.frame_pose(q)[:3, :3]
    return np.concatenate([base_R_tool.T @ base_force, np.zeros(3)])


def run(law, seconds, reference_at, base_force_at=lambda t, p: np.zeros(3)):
    q = law.q_command.copy()
    positions, commands = [], [q]
    for k in range(int(round(seconds / DT))):
        t = k * DT
        position = law.kinematics.frame_pose(q)[:3, 3]
        out = law.step(q, tool_wrench_for(law, q, base_force_at(t, position)), reference_at(t))
        q = out.q_command  # an ideal servo: the arm is where it was commanded
        positions.append(law.kinematics.frame_pose(q)[:3, 3])
        commands.append(q)
    return np.array(positions), np.array(commands)


def test_tracks_a_moving_reference_without_external_force(kinematics):
    law = make_law(kinematics)
    home = kinematics.frame_pose(kinematics.config.home)

    def circle(t):
        angle = 2 * np.pi * t / 4.0
        offset = 0.05 * np.array([np.cos(angle) - 1.0, np.sin(angle), 0.0])
        velocity = 0.05 * 2 * np.pi / 4.0 * np.array([-np.sin(angle), np.cos(angle), 0.0])
        return Reference(home[:3, 3] + offset, home[:3, :3], velocity)

    positions, _ = run(law, 4.0, circle)
    references = np.array([circle((k + 1) * DT).position for k in range(len(positions))])
    error = np.linalg.norm(positions - references, axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 2e-4


@pytest.mark.parametrize('stiffness', [500.0, 2000.0])
def test_a_constant_push_moves_the_tool_by_the_admittance_prediction(kinematics, stiffness):
    law = make_law(kinematics, stiffness=np.full(3, stiffness))
    home = kinematics.frame_pose(kinematics.config.home)
    hold = Reference(home[:3, 3], home[:3, :3])
    positions, _ = run(law, 3.0, lambda t: hold, lambda t, p: np.array([10.0, 0.0, 0.0]))
    moved = positions[-1] - home[:3, 3]
    assert moved[0] == pytest.approx(10.0 / stiffness, rel=0.02)
    assert abs(moved[1]) < 1e-4 and abs(moved[2]) < 1e-4


def test_with_a_guidance_handle_the_admittance_yields_to_the_person_not_the_process(kinematics):
    """The wrist reads a 30 N process pull (the belt) plus the person's 10 N; the handle reads
    the person's alone: the tool moves by the person's push over K, as if the pull were not
    there."""
    law = make_law(kinematics, stiffness=np.full(3, 500.0))
    home = kinematics.frame_pose(kinematics.config.home)
    hold = Reference(home[:3, 3], home[:3, :3])
    person, pull = np.array([0.0, 10.0, 0.0]), np.array([-30.0, 0.0, -5.0])
    q = law.q_command.copy()
    for _ in range(int(3.0 / DT)):
        q = law.step(q, tool_wrench_for(law, q, person + pull), hold,
                     guidance_force=person).q_command
    moved = law.kinematics.frame_pose(q)[:3, 3] - home[:3, 3]
    assert moved[1] == pytest.approx(10.0 / 500.0, rel=0.02)
    assert abs(moved[0]) < 1e-4 and abs(moved[2]) < 1e-4


def test_zero_stiffness_lets_a_push_move_the_tool_freely(kinematics):
    law = make_law(kinematics, stiffness=np.zeros(3), damping=np.full(3, 200.0))
    home = kinematics.frame_pose(kinematics.config.home)
    hold = Reference(home[:3, 3], home[:3, :3])
    positions, _ = run(law, 1.0, lambda t: hold, lambda t, p: np.array([0.0, 10.0, 0.0]))
    speed = (positions[-1, 1] - positions[-101, 1]) / (100 * DT)
    assert speed == pytest.approx(10.0 / 200.0, rel=0.02)  # F / D


def test_a_force_axis_in_contact_settles_at_its_setpoint(kinematics):
    law = make_law(kinematics, selection=np.array([1.0, 1.0, 0.0]),
                   force_kp=np.full(3, 0.002), force_ki=np.full(3, 0.01))
    home = kinematics.frame_pose(kinematics.config.home)
    wall = home[2, 3] - 0.002  # a surface 2 mm below the tool, 5 N/mm stiff, pushing up

    def contact(t, position):
        return np.array([0.0, 0.0, max(wall - position[2], 0.0) * 5000.0])

    reference = Reference(home[:3, 3], home[:3, :3], force_setpoint=np.array([0.0, 0.0, 8.0]))
    positions, _ = run(law, 4.0, lambda t: reference, contact)
    forces = np.array([contact(0, p)[2] for p in positions[-500:]])
    assert np.all(np.abs(forces - 8.0) < 1.0)
    assert abs(np.mean(forces) - 8.0) < 0.05
    assert abs(law.force_integral[2]) <= law.gains.force_integral_limit


def test_no_command_step_exceeds_the_velocity_limit(kinematics):
    law = make_law(kinematics, max_linear_speed=10.0, max_angular_speed=50.0)
    home = kinematics.frame_pose(kinematics.config.home)
    far = Reference(home[:3, 3] + [0.2, -0.2, 0.1], home[:3, :3] @ np.diag([1, -1, -1]))
    _, commands = run(law, 0.5, lambda t: far)
    steps = np.abs(np.diff(commands, axis=0))
    assert np.all(steps <= law.velocity_step * (1 + 1e-12))
    assert np.any(steps >= 0.99 * law.velocity_step)  # the limit was reached, not avoided


def test_cartesian_speed_and_compliant_offset_are_limited(kinematics):
    law = make_law(kinematics, max_linear_speed=0.1, stiffness=np.zeros(3),
                   max_compliant_offset=0.02)
    home = kinematics.frame_pose(kinematics.config.home)
    far = Reference(home[:3, 3] + [0.1, 0.0, 0.0], home[:3, :3])
    positions, _ = run(law, 0.3, lambda t: far)
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / DT
    assert speeds.max() < 0.1 * 1.05
    law = make_law(kinematics, stiffness=np.zeros(3), max_compliant_offset=0.02)
    hold = Reference(home[:3, 3], home[:3, :3])
    positions, _ = run(law, 3.0, lambda t: hold, lambda t, p: np.array([0.0, 0.0, 30.0]))
    assert positions[-1, 2] - home[2, 3] == pytest.approx(0.02, abs=5e-4)


def test_payload_gravity_and_bias_are_compensated(kinematics):
    law = HybridControlLaw(kinematics, ControlGains(), DT,
                           Payload(mass=0.8, center_of_mass=np.array([0.0, 0.0, 0.07])))
    q = kinematics.config.home
    law.reset(q)
    bias = np.array([1.5, -2.0, 0.7, 0.05, 0.02, -0.01])
    reading = law.gravity_wrench(kinematics.frame_pose(q)[:3, :3]) + bias
    law.tare(reading, q)
    # Tilt the tool: the payload's weight turns in the sensor frame, the bias does not.
    tilted = q + np.array([0.0, 0.0, 0.0, 0.3, 0.2, 0.5])
    base_R_tool = kinematics.frame_pose(tilted)[:3, :3]
    pushed = law.gravity_wrench(base_R_tool) + bias
    pushed[:3] += base_R_tool.T @ np.array([4.0, 0.0, 0.0])  # plus a real 4 N push along x
    reading, filtered = law.sense(pushed, base_R_tool)
    assert np.allclose(reading[:3], [4.0, 0.0, 0.0], atol=1e-9)
    assert np.allclose(filtered, reading, atol=1e-9)  # the filter's first sample
    reading, filtered = law.sense(pushed * 0.0, base_R_tool)  # the filter lags a step
    assert not np.allclose(filtered, reading)


def test_gains_are_validated():
    with pytest.raises(ValueError, match='selection'):
        ControlGains(selection=np.array([1.0, 0.5, 0.0]))
    with pytest.raises(ValueError, match='mass'):
        ControlGains(mass=np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match='positive'):
        ControlGains(max_linear_speed=float('nan'))
