"""A learned path followed on the simulated UR10e: policy_server -> hybrid_controller -> sim."""

import time

import numpy as np
import rclpy
from conftest import wait_until
from geometry_msgs.msg import PoseStamped
from nav_msgs.srv import GetPlan
from test_policy_service import call, trained_policy

from bc_policy.metrics import distance_to_polyline
from belt_common.messages import matrix_to_pose, pose_to_matrix
from belt_common.process_graph import NodeProcess
from belt_common.qos import STATE_SUBSCRIBER_QOS


def test_the_controller_follows_a_path_generated_by_the_policy(ros_node, tmp_path):
    checkpoint = tmp_path / 'policy.safetensors'
    board, kinematics, home = trained_policy(checkpoint)
    nodes = [NodeProcess('sim_bridge', 'sim', {'with_belt': False}, log_path=tmp_path / 'sim.log'),
             NodeProcess('hybrid_controller', 'hybrid_controller',
                         {'topics.reference': '/policy_server/trajectory',
                          'loop.require_wrench': False},
                         log_path=tmp_path / 'hybrid_controller.log'),
             NodeProcess('bc_policy', 'policy_server', {'policy_path': str(checkpoint)},
                         log_path=tmp_path / 'policy_server.log')]
    tool_positions = []
    ros_node.create_subscription(
        PoseStamped, '/hybrid_controller/tool_pose',
        lambda m: tool_positions.append(pose_to_matrix(m.pose)[:3, 3]), STATE_SUBSCRIBER_QOS)
    try:
        for node in nodes:
            node.start()
        assert wait_until(lambda: len(tool_positions) > 10, 30.0, ros_node), \
            (tmp_path / 'hybrid_controller.log').read_text()
        request = GetPlan.Request()  # empty start: the sim's current pose
        request.goal.header.frame_id = 'base_link'
        request.goal.pose = matrix_to_pose(board.base_T_pulley(board.target))
        path = call(ros_node, request)
        assert len(path.poses) > 12, (tmp_path / 'policy_server.log').read_text()
        planned = np.array([pose_to_matrix(p.pose)[:3, 3] for p in path.poses])
        duration = (path.poses[-1].header.stamp.sec - path.poses[0].header.stamp.sec) + 1.0
        tool_positions.clear()
        deadline = time.monotonic() + duration + 20.0
        while time.monotonic() < deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.1)
            if len(tool_positions) > 50 and np.linalg.norm(tool_positions[-1] - planned[-1]) < 5e-4:
                break
        measured = np.array(tool_positions)
        assert all(node.running() for node in nodes)
    finally:
        codes = [node.stop() for node in nodes]
    assert codes == [0, 0, 0]
    assert np.linalg.norm(measured[-1] - planned[-1]) < 1e-3
    assert np.linalg.norm(measured[-1] - board.base_p_goal) < 3e-3
    deviation = distance_to_polyline(measured, planned)
    assert np.sqrt(np.mean(deviation ** 2)) < 2e-3
    # It moved along the whole path (not stuck at the start).
    assert np.linalg.norm(measured[0] - planned[-1]) > 0.03  # start to goal: 41 mm
