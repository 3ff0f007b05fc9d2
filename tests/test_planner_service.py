"""The plan service from another process: belt paths for good requests, empty for bad ones."""

import numpy as np
from nav_msgs.srv import GetPlan

from belt_common.kinematics import Kinematics
from belt_common.messages import matrix_to_pose, pose_to_matrix, time_to_nanoseconds
from belt_common.process_graph import NodeProcess
from belt_common.service_calls import call_service, set_parameters
from belt_description.task_board import load_task_board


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

        # A pulley moved 5 mm along the board: the path ends 5 mm further along too.
        moved = pulley.copy()
        moved[:3, 3] += [0.005, 0.0, 0.0]
        path = plan(ros_node, plan_request(start, moved))
        last = pose_to_matrix(path.poses[-1].pose)[:3, 3]
        assert np.linalg.norm(last - (board.base_p_goal + [0.005, 0.0, 0.0])) < 2e-3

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
