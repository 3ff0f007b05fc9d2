"""The PyBullet world: same geometry as the planner's Pinocchio/coal model; servo behaviour."""

import numpy as np
import pinocchio as pin
import pytest

from belt_description.collision import build_collision_model
from belt_description.kinematics import Kinematics
from sim_bridge.world import SimWorld


@pytest.fixture(scope='module')
def world():
    world = SimWorld(with_belt=False)
    yield world
    world.close()


def test_board_has_plate_and_four_parts_per_pulley(world):
    assert len(world.board_bodies) == 1 + 4 * len(world.board.pulleys)
    assert {'plate', 'small_pulley_groove', 'large_pulley_upper_flange'} <= set(world.board_bodies)


def test_distances_agree_between_coal_and_pybullet(world):
    kinematics = Kinematics()
    model = build_collision_model(kinematics, world.board)
    data = model.createData()
    pairs = [(model.geometryObjects[p.first].name, model.geometryObjects[p.second].name)
             for p in model.collisionPairs]
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(5):
        q = kinematics.config.home + rng.uniform(-0.3, 0.3, size=6)
        pin.computeDistances(kinematics.model, kinematics.data, model, data, q)
        world.set_arm(q)
        for link, part in [('gripper_link', 'plate'), ('gripper_link', 'small_pulley_groove'),
                           ('wrist_3_link', 'large_pulley_upper_flange')]:
            coal_distance = data.distanceResults[pairs.index((f'{link}_0', part))].min_distance
            points = world.client.getClosestPoints(world.robot_id, world.board_bodies[part], 2.0,
                                                   linkIndexA=world.link_indices[link])
            bullet_distance = min(point[8] for point in points)
            # Bullet keeps a collision margin of about 1 mm around convex shapes.
            assert bullet_distance == pytest.approx(coal_distance, abs=2.5e-3)
            checked += 1
    assert checked == 15


def test_servo_holds_still_and_tracks_a_ramp_within_velocity_limits(world):
    home = world.robot_config.home
    world.set_arm(home)
    for _ in range(500):
        world.step()
    assert np.max(np.abs(world.joints().position - home)) < 1e-4  # 1 s of gravity

    # Toward the arm pointing straight up, clear of the board, so no contact disturbs it.
    upright = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    rate = 0.5 * np.sign(upright - home)  # rad/s on every joint, below all limits
    lag = []
    for step in range(1, 501):
        target = home + rate * step * world.timestep
        world.command(target)
        world.step()
        lag.append(np.max(np.abs(world.joints().position - target)))
    assert max(lag[50:]) < 2e-3  # rate x servo time constant (0.004 s) = 2 mrad

    world.command(upright)
    peak = 0.0
    for _ in range(100):
        world.step()
        assert not world.client.getContactPoints(bodyA=world.robot_id)
        peak = max(peak, np.max(np.abs(world.joints().velocity)
                                / world.robot_config.urdf_limits.velocity))
    assert peak <= 1.001  # the velocity motor overshoots its target by < 0.1 %


def test_rejects_a_timestep_outside_the_supported_range():
    with pytest.raises(ValueError, match='timestep'):
        SimWorld(timestep=0.5)
