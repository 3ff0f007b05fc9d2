"""The policy server from another process: learned belt paths for good requests, empty
paths for bad ones, a clear refusal of a bad checkpoint."""

import json

import numpy as np
from conftest import wait_until
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path as PathMessage
from nav_msgs.srv import GetPlan
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from bc_policy import synthetic
from bc_policy.policy_config import load_policy_config
from bc_policy.training import train
from belt_common.kinematics import Kinematics
from belt_common.messages import matrix_to_pose, pose_to_matrix, time_to_nanoseconds
from belt_common.process_graph import NodeProcess
from belt_common.qos import LATCHED_QOS
from belt_common.service_calls import call_service
from belt_description.task_board import load_task_board

SERVICE = '/policy_server/generate_path'


def call(node, request, timeout=30.0):
    """The policy server's path for `request`."""
    return call_service(node, GetPlan, SERVICE, request, timeout).plan


def request_for(goal_matrix, start_matrix=None):
    request = GetPlan.Request()
    request.goal.header.frame_id = 'base_link'
    request.goal.pose = matrix_to_pose(goal_matrix)
    if start_matrix is not None:
        request.start.header.frame_id = 'base_link'
        request.start.pose = matrix_to_pose(start_matrix)
    return request


def trained_policy(path):
    """A small policy trained here on synthetic demonstrations around the task's grasp
    point (a few seconds)."""
    board, kinematics = load_task_board(), Kinematics()
    home = kinematics.frame_pose(kinematics.config.home)
    task = synthetic.task_from_board(board, Rotation.from_matrix(home[:3, :3]).as_quat(),
                                     start_spread=0.005)
    demonstrations = synthetic.demonstrations(task, 12, seed=5)
    config = load_policy_config().replace('model', hidden_layers=(64, 64, 64))
    # 200 epochs: at 100 the phase-aware policy still ended 2.6-3.6 mm from the goal (from
    # starts within 1 mm of home), at 200 0.2-1.0 mm; a second either way.
    config = config.replace('training', max_epochs=200)
    policy, _ = train(demonstrations[:10], demonstrations[10:],
                      board.base_T_pulley(board.target)[:3, 3], config, progress=False)
    policy.save(path)
    return board, kinematics, home


def test_policy_server_generates_paths_and_refuses_bad_requests(ros_node, tmp_path):
    checkpoint = tmp_path / 'policy.safetensors'
    board, kinematics, home = trained_policy(checkpoint)
    pulley = board.base_T_pulley(board.target)
    received = {}
    ros_node.create_subscription(PathMessage, '/policy_server/path',
                                 lambda m: received.__setitem__('path', m), LATCHED_QOS)
    ros_node.create_subscription(JointTrajectory, '/policy_server/trajectory',
                                 lambda m: received.__setitem__('trajectory', m), LATCHED_QOS)
    ros_node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: received.__setitem__('diagnostics', m), 10)
    log = tmp_path / 'policy_server.log'
    server = NodeProcess('bc_policy', 'policy_server', {'policy_path': str(checkpoint)},
                         log_path=log).start()
    try:
        start = home.copy()
        start[:3, 3] += [0.002, -0.003, 0.001]
        path = call(ros_node, request_for(pulley, start))
        assert len(path.poses) > 12 and path.header.frame_id == 'base_link'
        positions = np.array([pose_to_matrix(p.pose)[:3, 3] for p in path.poses])
        assert np.linalg.norm(positions[0] - start[:3, 3]) < 1e-6
        assert np.linalg.norm(positions[-1] - board.base_p_goal) < 3e-3
        stamps = np.array([time_to_nanoseconds(p.header.stamp) for p in path.poses])
        assert np.all(np.diff(stamps) > 0)
        assert wait_until(lambda: 'path' in received and 'trajectory' in received, 10.0,
                          ros_node)
        trajectory = received['trajectory']
        assert len(trajectory.points) == len(path.poses)
        assert list(trajectory.joint_names) == list(kinematics.config.joint_names)
        last = np.array(trajectory.points[-1].positions)
        assert np.linalg.norm(kinematics.frame_pose(last)[:3, 3] - positions[-1]) < 1e-4

        bad = {}
        nan_goal = pulley.copy()
        nan_goal[1, 3] = np.nan
        bad['NaN'] = request_for(nan_goal, start)
        far = pulley.copy()
        far[:3, 3] = [2.5, 0.0, 0.5]
        bad['outside the states the policy was trained on'] = request_for(far, start)
        unreachable = home.copy()
        unreachable[:3, 3] = [3.0, 0.0, 0.0]
        bad["out of the robot's reach"] = request_for(pulley, unreachable)
        # A pulley 15 mm lower than the board's: the learned motion, carried down with it,
        # takes the gripper 6 mm into the board's pulley (the nominal one clears it by 5 mm).
        lowered = pulley.copy()
        lowered[:3, 3] -= 0.015 * board.base_T_board[:3, 2]
        bad['the learned path fails its checks: collision violated by'] = request_for(lowered,
                                                                                      start)
        bad['no /joint_states received within 5 s'] = request_for(pulley)
        for reason, request in bad.items():
            assert len(call(ros_node, request).poses) == 0, reason

        # The current pose from /joint_states is the start when none is given.
        publisher = ros_node.create_publisher(JointState, '/joint_states', 10)

        def publish_home():
            message = JointState(name=list(kinematics.config.joint_names),
                                 position=kinematics.config.home.tolist())
            message.header.stamp = ros_node.get_clock().now().to_msg()
            publisher.publish(message)

        timer = ros_node.create_timer(0.05, publish_home)
        wait_until(lambda: False, 1.0, ros_node)
        path = call(ros_node, request_for(pulley))
        ros_node.destroy_timer(timer)
        assert len(path.poses) > 12
        first = pose_to_matrix(path.poses[0].pose)[:3, 3]
        assert np.linalg.norm(first - home[:3, 3]) < 1e-6

        assert wait_until(lambda: 'diagnostics' in received and any(
            s.name == 'policy_server' for s in received['diagnostics'].status), 5.0, ros_node)
        status = next(s for s in received['diagnostics'].status if s.name == 'policy_server')
        values = {v.key: v.value for v in status.values}
        assert values['policy_loaded'] == 'True'
        assert json.loads(values['validation_rmse_mm']) < 3.0
        assert server.running()
    finally:
        assert server.stop() == 0
    text = log.read_text()
    for reason in bad:
        assert reason in text, reason
    assert 'Traceback' not in text


def test_policy_server_without_a_policy_answers_empty_paths(ros_node, tmp_path):
    log = tmp_path / 'policy_server.log'
    server = NodeProcess('bc_policy', 'policy_server', log_path=log).start()
    try:
        board = load_task_board()
        assert len(call(ros_node, request_for(board.base_T_pulley(board.target))).poses) == 0
        assert server.running()
    finally:
        assert server.stop() == 0
    assert 'no policy loaded' in log.read_text()


def test_a_bad_checkpoint_stops_the_server_with_a_clear_error(tmp_path):
    truncated = tmp_path / 'truncated.safetensors'
    truncated.write_bytes(b'\x10\x00\x00\x00\x00\x00\x00\x00{"__metadata__"')
    for checkpoint, words in ((tmp_path / 'missing.safetensors', 'does not exist'),
                              (truncated, 'not a readable safetensors checkpoint')):
        log = tmp_path / f'{checkpoint.stem}.log'
        server = NodeProcess('bc_policy', 'policy_server', {'policy_path': str(checkpoint)},
                             log_path=log).start()
        try:
            server.process.wait(timeout=30)
        finally:
            server.stop()
        text = log.read_text()
        assert server.process.returncode == 2, text
        assert str(checkpoint) in text and words in text
        assert 'Traceback' not in text
