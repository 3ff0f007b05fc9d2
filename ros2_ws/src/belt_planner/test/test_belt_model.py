"""Belt model: loop geometry against an independent convex hull, gradients, Hunt-Crossley."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from belt_description.task_board import load_task_board
from belt_planner.belt_model import BeltModel, HuntCrossley


@pytest.fixture(scope='module')
def board():
    return load_task_board()


@pytest.fixture(scope='module')
def model(board):
    return BeltModel(board)


def base_points(board, board_points):
    return board_points @ board.base_T_board[:3, :3].T + board.base_T_board[:3, 3]


def test_seated_belt_is_stretched_about_0_9_percent(board, model):
    # The gripper on the target's pitch circle, far side, in the groove plane: the belt
    # lies on both pitch circles, the open-belt path of the task.
    target = board.target_pulley
    point = np.append(target.board_p_center[:2] + [target.pitch_radius, 0.0],
                      target.groove_height)
    state = model.state(base_points(board, point[None]))
    assert state.wrap[0] == pytest.approx(1.0)
    assert state.length[0] == pytest.approx(board.seated_path_length(), abs=1e-9)
    stretch = state.elongation[0] / board.belt.loop_length
    assert 0.007 < stretch < 0.010  # 403.1 mm on a 400 mm loop: 0.78 %


def test_in_plane_loop_is_the_convex_hull_perimeter(board, model):
    # Independent reference: scipy's convex hull of densely sampled pitch circles plus G.
    angles = np.linspace(0.0, 2.0 * np.pi, 20000, endpoint=False)
    start, target = board.start_pulley, board.target_pulley
    circle = np.column_stack([np.cos(angles), np.sin(angles)])
    samples = {'free': start.board_p_center[:2] + start.pitch_radius * circle}
    samples['wrapped'] = np.vstack([samples['free'],
                                    target.board_p_center[:2] + target.pitch_radius * circle])
    rng = np.random.default_rng(3)
    z = start.groove_height  # both grooves share the plane, so no out-of-plane segments
    worst = 0.0
    for g in rng.uniform([-0.12, -0.08], [0.16, 0.08], (200, 2)):
        point = np.append(g, z)[None]
        for name, hull in (('free', model._free), ('wrapped', model._wrapped)):
            length, _ = hull.loop(point)
            reference = ConvexHull(np.vstack([samples[name], g])).area  # 2D: perimeter
            worst = max(worst, abs(length[0] - reference))
    assert worst < 1e-7


def test_loop_length_gradient_matches_finite_differences(board, model):
    rng = np.random.default_rng(0)
    points = base_points(board, rng.uniform([-0.1, -0.08, 0.03], [0.15, 0.08, 0.16], (400, 3)))
    state = model.state(points)
    step = 1e-7
    numeric = np.column_stack([
        (model.state(points + step * e).length - model.state(points - step * e).length)
        / (2 * step) for e in np.eye(3)])
    error = np.abs(numeric - state.gradient)
    # Central differences of a C1 function: tiny errors, larger only next to the points
    # where the loop's second derivative jumps (a segment's neighbour changes).
    assert np.median(error) < 1e-8 and np.max(error) < 1e-4
    assert np.max(np.abs(state.gradient)) > 0.5  # not trivially zero


def test_height_lengthens_the_free_loop_by_pythagoras(board, model):
    start = board.start_pulley
    rho, height = 0.14, 0.05
    point = np.array([start.board_p_center[0] + rho, 0.0, start.groove_height + height])
    tangent = np.sqrt(rho ** 2 - start.pitch_radius ** 2)
    arc = start.pitch_radius * (2 * np.pi - 2 * np.arccos(start.pitch_radius / rho))
    expected = arc + 2 * np.sqrt(tangent ** 2 + height ** 2)
    assert model.state(base_points(board, point[None])).length[0] == pytest.approx(expected,
                                                                                  abs=1e-12)


def test_task_starts_in_tension_and_vectorises(board, model):
    single = [model.state(board.base_p_grasp).elongation[0],
              model.state(board.base_p_goal).elongation[0]]
    both = model.state(np.array([board.base_p_grasp, board.base_p_goal])).elongation
    assert np.allclose(single, both)
    assert 0.0 < single[0] < 0.005 < single[1]
    with pytest.raises(ValueError, match='finite'):
        model.state(np.array([[np.nan, 0.0, 0.0]]))


def test_hunt_crossley_force_and_derivatives():
    hc = HuntCrossley(k=1500.0, beta=1.2, lam=300.0)
    d = np.array([-0.001, 0.0, 0.002, 0.01])
    rate = np.array([0.1, 0.1, 0.05, -0.02])
    force = hc.force(d, rate)
    assert force[0] == 0.0 and force[1] == 0.0  # slack
    assert force[2] == pytest.approx(0.002 ** 1.2 * (1500.0 + 300.0 * 0.05))
    assert np.all(hc.force(np.array([0.01]), np.array([-100.0])) == 0.0)  # clamped at 0
    slope_d, slope_rate = hc.force_derivatives(d, rate)
    h = 1e-8
    assert slope_d[3] == pytest.approx((hc.force(d[3] + h, rate[3]) - hc.force(d[3] - h, rate[3]))
                                       / (2 * h), rel=1e-6)
    assert slope_rate[2] == pytest.approx(300.0 * 0.002 ** 1.2)
    assert slope_d[0] == 0.0
    assert hc.force(hc.elongation_for_force(7.0)) == pytest.approx(7.0)
    with pytest.raises(ValueError):
        HuntCrossley(k=-1.0, beta=1.0, lam=0.0)
