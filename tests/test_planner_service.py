"""The plan service from another process: belt paths through the seating via points for good
requests, empty for bad ones, an immediate named refusal for infeasible ones."""

import json

import numpy as np
from conftest import wait_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan

from belt_common.kinematics import Kinematics
from belt_common.messages import matrix_to_pose, pose_to_matrix, time_to_nanoseconds
from belt_common.process_graph import NodeProcess
from belt_common.service_calls import call_service, set_parameters
from belt_description.task_board import load_task_board
from belt_planner.planner_config import load_planner_params, via_tolerance


def plan_request(start_matrix, goal_matrix):
    request = GetPlan.Request()
    request.start.header.frame_id = request.goal.header.frame_id = 'base_link'
    request.start.pose = matrix_to_pose(start_matrix)
    request.goal.pose = matrix_to_pose(goal_matrix)
    return request


def plan(node, request):
    return call_service(node, GetPlan, '/planner/plan', request, timeout=30.0).plan


def set_parameter(node, name, value):
    return set_parameters(node, 'planner', {name: value})[0]


def test_plan_service_plans_belt_paths_and_refuses_bad_requests(ros_node, tmp_path):
    kinematics, board = Kinematics(), load_task_board()
    start = kinematics.frame_pose(kinematics.config.home)
    pulley = board.base_T_pulley(board.target)
    log = tmp_path / 'planner.log'
    planner = NodeProcess('belt_planner', 'planner', log_path=log).start()
    try:
        path = plan(ros_node, plan_request(start, pulley))
        assert len(path.poses) == 50 and path.header.frame_id == 'base_link'
        positions = np.array([pose_to_matrix(p.pose)[:3, 3] for p in path.poses])
        assert np.linalg.norm(positions[0] - start[:3, 3]) < 1e-5
        assert np.linalg.norm(positions[-1] - board.base_p_goal) < 2e-3
        stamps = np.array([time_to_nanoseconds(p.header.stamp) for p in path.poses])
        assert np.all(np.diff(stamps) > 0)  # time-parametrised
        assert (stamps[-1] - stamps[0]) * 1e-9 >= 7.9  # at least the nominal duration

        # A pulley moved 2 mm along the board: the path ends 2 mm further along too.
        moved = pulley.copy()
        moved[:3, 3] += [0.002, 0.0, 0.0]
        path = plan(ros_node, plan_request(start, moved))
        last = pose_to_matrix(path.poses[-1].pose)[:3, 3]
        assert np.linalg.norm(last - (board.base_p_goal + [0.002, 0.0, 0.0])) < 2e-3

        bad = {}
        nan_goal = pulley.copy()
        nan_goal[0, 3] = np.nan
        bad['NaN'] = plan_request(start, nan_goal)
        request = plan_request(start, pulley)
        request.goal.pose.orientation.w = 2.0
        bad['norm'] = request
        far = pulley.copy()
        far[:3, 3] = [2.5, 0.0, 0.5]
        bad['from the task board'] = plan_request(start, far)
        tilted = pulley.copy()
        tilted[:3, :3] = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
        bad['tilted'] = plan_request(start, tilted)
        in_board = start.copy()
        in_board[:3, 3] = board.base_T_board[:3, 3] + [0.0, 0.0, -0.03]  # gripper in the plate
        bad['collision'] = plan_request(in_board, pulley)
        for reason, request in bad.items():
            assert len(plan(ros_node, request).poses) == 0, reason
        # A change the whole configuration cannot take is refused when it is set, saying why.
        refused = set_parameter(ros_node, 'force.lower', 40.0)  # above force.upper
        assert not refused.successful and 'exceeds force.upper' in refused.reason
        assert not set_parameter(ros_node, 'force.upper', 1e6).successful  # out of range
        assert set_parameter(ros_node, 'force.lower', 1.0).successful
        # ... and after all of that the node still plans.
        assert len(plan(ros_node, plan_request(start, pulley)).poses) == 50
        assert planner.running()
        text = log.read_text()
        for words in ('NaN', 'norm', 'from the task board', 'tilted', 'in collision'):
            assert words in text, words
    finally:
        assert planner.stop() == 0


# Target-pulley offsets (board x, y, mm) no other test uses, all inside the 20 mm disc the
# planner accepts: on today's board they alternate between ones the model can plan and ones
# it must refuse (goal force above the band, slack, a waypoint the belt passes slack), so
# every refusal is followed by a request that is solved.
OFFSETS_MM = [(1.5, -4.5), (9.5, -3.5), (-2.5, 13.5), (-12.5, 1.5), (3.5, 7.5), (-5.5, 9.5),
              (0.5, -16.5), (6.5, 15.5), (2.5, 0.5)]
FEASIBILITY_CAUSES = {'goal_force', 'via_force', 'workspace', 'reach', 'via_collision',
                      'goal_collision'}
# A refusal comes from checks that take milliseconds (the benchmark's p99 is the figure);
# a solve takes a tenth of a second or more. This bound only tells the two apart.
IMMEDIATE_MS = 250.0


def test_every_offset_gets_a_path_through_the_via_points_or_an_immediate_named_refusal(
        ros_node, tmp_path):
    kinematics, nominal = Kinematics(), load_task_board()
    config = load_planner_params()
    start = kinematics.frame_pose(kinematics.config.home)
    statuses: list[DiagnosticStatus] = []
    subscription = ros_node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend(s for s in m.status if s.name == 'planner: last plan'), 10)
    planner = NodeProcess('belt_planner', 'planner', log_path=tmp_path / 'planner.log').start()
    outcomes = []
    try:
        # The first answer's status must not go out before the subscription has matched.
        assert wait_until(lambda: subscription.get_publisher_count() > 0, 30.0, ros_node)
        for offset_mm in OFFSETS_MM:
            offset = np.array(offset_mm) * 1e-3
            board = nominal.with_target_offset(offset)
            seen = len(statuses)
            path = plan(ros_node, plan_request(start, board.base_T_pulley(board.target)))
            assert wait_until(lambda: len(statuses) > seen, 10.0, ros_node), offset_mm
            status = statuses[-1]
            values = {v.key: json.loads(v.value) for v in status.values}
            if len(path.poses) == 0:
                assert status.level == DiagnosticStatus.ERROR, offset_mm
                assert values['cause'] in FEASIBILITY_CAUSES, (offset_mm, status.message)
                assert values['refused_after_ms'] < IMMEDIATE_MS, (offset_mm, values)
                assert status.message.startswith('refused: ') and ' N' in status.message
                outcomes.append('refused')
                continue
            assert status.level == DiagnosticStatus.OK, (offset_mm, status.message)
            positions = np.array([pose_to_matrix(p.pose)[:3, 3] for p in path.poses])
            stamps = np.array([time_to_nanoseconds(p.header.stamp) for p in path.poses]) * 1e-9
            assert np.linalg.norm(positions[0] - start[:3, 3]) < 1e-5
            assert np.linalg.norm(positions[-1] - board.base_p_goal) < 2e-3, offset_mm
            # Through each waypoint, each inside the box of its seating via point about the
            # moved pulley.
            via = np.array(values['waypoints_angle_radius_height'])
            seating = np.array([[v.angle, v.radius, v.height]
                                for v in board.seating_motion.via[:-1]])
            assert via.shape == seating.shape
            assert np.all(np.abs(via - seating) <= via_tolerance(config).half_widths + 1e-5)
            board_p = board.board_p_about_target(via)
            base_p = board_p @ board.base_T_board[:3, :3].T + board.base_T_board[:3, 3]
            for point in base_p:
                passed = np.min(np.linalg.norm(positions - point, axis=1))
                assert passed <= np.sqrt(3) * config.tolerances.waypoint, (offset_mm, passed)
            speed = np.linalg.norm(np.diff(positions, axis=0), axis=1) / np.diff(stamps)
            assert speed.max() <= board.seating_motion.speed * 1.001
            assert values['force_min_n'] >= config.force.lower - config.tolerances.force
            assert values['force_max_n'] <= config.force.upper + config.tolerances.force
            outcomes.append('planned')
        assert planner.running()
        # Both kinds were asked, and the node answered every request after a refusal.
        assert outcomes.count('planned') >= 2 and outcomes.count('refused') >= 2, outcomes
        assert all(after == 'planned' for before, after in zip(outcomes, outcomes[1:])
                   if before == 'refused'), outcomes
    finally:
        assert planner.stop() == 0
