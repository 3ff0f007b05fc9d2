"""The graph plans, follows and records a path on the simulated UR10e (the demo's figures)."""

import json
import subprocess

import numpy as np
import rclpy
from nav_msgs.srv import GetPlan

from belt_description.kinematics import Kinematics
from belt_description.messages import matrix_to_pose, pose_to_matrix
from belt_description.process_graph import NodeProcess, executable_path
from demo_recorder.recorder import DEFAULT_TOPICS


def plan(node, goal_matrix, start_matrix):
    client = node.create_client(GetPlan, '/planner/plan')
    assert client.wait_for_service(timeout_sec=20.0)
    request = GetPlan.Request()
    request.start.header.frame_id = request.goal.header.frame_id = 'base_link'
    request.start.pose, request.goal.pose = matrix_to_pose(start_matrix), matrix_to_pose(goal_matrix)
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
    assert future.done()
    return future.result().plan


def test_plan_service_reaches_reachable_goals_and_refuses_unreachable_ones(ros_node, tmp_path):
    kinematics = Kinematics()
    start = kinematics.frame_pose(kinematics.config.home)
    planner = NodeProcess('belt_planner', 'planner', log_path=tmp_path / 'planner.log').start()
    try:
        goal = start.copy()
        goal[:3, 3] += [0.1, -0.05, 0.08]
        path = plan(ros_node, goal, start)
        assert len(path.poses) == 50
        assert path.header.frame_id == 'base_link'
        first, last = (pose_to_matrix(path.poses[i].pose) for i in (0, -1))
        assert np.linalg.norm(first[:3, 3] - start[:3, 3]) < 1e-5
        assert np.linalg.norm(last[:3, 3] - goal[:3, 3]) < 1e-5

        unreachable = start.copy()
        unreachable[:3, 3] = [3.0, 0.0, 0.5]
        assert len(plan(ros_node, unreachable, start).poses) == 0
        assert 'unreachable' in (tmp_path / 'planner.log').read_text()
        assert planner.running()  # a refused request does not take the node down
    finally:
        assert planner.stop() == 0


def test_demo_follows_the_plan_and_records_it(tmp_path):
    demo = subprocess.run([str(executable_path('sim_bridge', 'demo')), '--output-dir',
                           str(tmp_path), '--timeout', '60'], capture_output=True, text=True,
                          timeout=240)
    assert demo.returncode == 0, demo.stdout + demo.stderr
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['final_position_error_mm'] < 2.0
    assert summary['path_deviation_rms_mm'] < 2.0
    assert summary['tool_pose_samples'] > 100
    assert all(code == 0 for code in summary['exit_codes'].values())
    # The episode bag reads back identically through rosbags and the mcap library, with a
    # connection for every configured topic that has a publisher in this graph, and the
    # recorder keeps the sim's 500 Hz joint states (it used to drop samples above ~1500 msg/s).
    by_rosbags, by_mcap = summary['messages']['rosbags'], summary['messages']['mcap']
    assert {topic: n for topic, n in by_rosbags.items() if n} == by_mcap
    assert {'/joint_states', '/hybrid_controller/tool_pose', '/planner/trajectory',
            '/planner/path'} <= set(by_rosbags) <= set(DEFAULT_TOPICS)
    assert sum(by_mcap.values()) > 100
    # The sim itself publishes somewhat below 500 Hz when the machine is loaded (measured
    # 449-500 Hz here); what the recorder receives it writes.
    assert summary['recorded_joint_states_hz'] > 400.0
    assert 'dropped 0' in summary['recorder']
