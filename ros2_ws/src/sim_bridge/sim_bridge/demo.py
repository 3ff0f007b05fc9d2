"""The graph's main job in simulation: plan, follow and record one path on the sim UR10e.

Starts the node processes (sim, hybrid_controller, planner, recorder), calls the plan
service with the target pulley as goal (a belt-force-constrained path over it into its
groove plane), lets the controller follow the plan
while the recorder writes an MCAP episode, reads the bag back with two independent readers
and reports tracking figures as JSON. This grows into the end-to-end experiment.

    demo [--output-dir out/demo] [--timeout 60]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from nav_msgs.srv import GetPlan
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from std_srvs.srv import Trigger

from belt_description.kinematics import Kinematics
from belt_description.messages import matrix_to_pose, pose_to_matrix
from belt_description.process_graph import NodeProcess
from belt_description.ros_helpers import STATE_SUBSCRIBER_QOS
from belt_description.task_board import load_task_board



def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Shortest distance from each point to a polyline (both (N, 3))."""
    starts, ends = polyline[:-1], polyline[1:]
    segments = ends - starts
    lengths = np.maximum(np.einsum('ij,ij->i', segments, segments), 1e-18)
    offsets = points[:, None, :] - starts[None, :, :]
    fractions = np.clip(np.einsum('nij,ij->ni', offsets, segments) / lengths, 0.0, 1.0)
    nearest = starts[None] + fractions[..., None] * segments[None]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1)


def count_messages(bag: Path) -> dict:
    """Messages per topic as read by rosbags and, independently, by the mcap library."""
    with Reader(bag) as reader:
        by_rosbags = {connection.topic: connection.msgcount for connection in reader.connections}
        duration = reader.duration * 1e-9
    by_mcap: dict[str, int] = {}
    for mcap_file in sorted(bag.glob('*.mcap')):
        with open(mcap_file, 'rb') as stream:
            for _, channel, _ in make_reader(stream).iter_messages():
                by_mcap[channel.topic] = by_mcap.get(channel.topic, 0) + 1
    return {'rosbags': by_rosbags, 'mcap': by_mcap, 'duration_s': duration}


class DemoClient(Node):
    def __init__(self) -> None:
        super().__init__('demo_client')
        self.tool_positions: list[np.ndarray] = []
        self.create_subscription(PoseStamped, '/hybrid_controller/tool_pose',
                                 self._on_tool_pose, STATE_SUBSCRIBER_QOS)

    def _on_tool_pose(self, message: PoseStamped) -> None:
        self.tool_positions.append(pose_to_matrix(message.pose)[:3, 3])

    def call(self, service_type, name: str, request, timeout: float):
        client = self.create_client(service_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'service {name} did not come up within {timeout:.0f} s')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self, future, timeout_sec=timeout)
        if not future.done():
            raise RuntimeError(f'service {name} did not answer within {timeout:.0f} s')
        return future.result()

    def wait_for_tool_pose(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not self.tool_positions:
            if time.monotonic() > deadline:
                raise RuntimeError(f'no /hybrid_controller/tool_pose within {timeout:.0f} s; '
                                   'see logs/sim.log and logs/hybrid_controller.log')
            rclpy.spin_once(self, timeout_sec=0.05)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.05)


def run(output_dir: Path, timeout: float) -> dict:
    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / 'logs').mkdir(exist_ok=True)
    bags = output_dir / 'bags'
    # The belt stays out of this tracking demo (its path is no belt task, and the belt's
    # ~0.4 ms per step costs the real-time graph its 500 Hz on a loaded 2-core machine);
    # the experiment runner will switch it on.
    nodes = [NodeProcess('sim_bridge', 'sim', {'with_belt': False}),
             NodeProcess('hybrid_controller', 'hybrid_controller'),
             NodeProcess('belt_planner', 'planner'),
             NodeProcess('demo_recorder', 'recorder', {'output_dir': str(bags)})]
    kinematics, board = Kinematics(), load_task_board()
    # The plan's goal is the target pulley; the planner works out where the gripper ends.
    base_T_pulley = board.base_T_pulley(board.target)
    gripper_goal = board.base_p_goal

    rclpy.init()
    client = DemoClient()
    summary: dict = {}
    try:
        for node in nodes:
            node.log_path = output_dir / 'logs' / f'{node.executable}.log'
            node.start()
        print(f'[demo] started {[node.executable for node in nodes]}; logs in '
              f'{output_dir / "logs"}', flush=True)
        client.wait_for_tool_pose(timeout)  # the sim and controller are up and talking
        started = client.call(Trigger, '/recorder/start', Trigger.Request(), timeout)
        if not started.success:
            raise RuntimeError(f'recorder: {started.message}')
        client.spin_for(1.0)  # let the recorder's subscriptions match their publishers

        request = GetPlan.Request()
        request.goal.header.frame_id = kinematics.config.base_frame
        request.goal.pose = matrix_to_pose(base_T_pulley)
        plan = client.call(GetPlan, '/planner/plan', request, timeout).plan
        if not plan.poses:
            raise RuntimeError('the planner found no plan; see logs/planner.log')
        planned = np.array([pose_to_matrix(pose.pose)[:3, 3] for pose in plan.poses])
        print(f'[demo] planned {len(plan.poses)} waypoints; following', flush=True)

        client.tool_positions.clear()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            client.spin_for(0.2)
            if (len(client.tool_positions) > 50
                    and np.linalg.norm(client.tool_positions[-1] - gripper_goal) < 5e-4):
                break
        client.spin_for(0.5)  # settle
        measured = np.array(client.tool_positions)
        stopped = client.call(Trigger, '/recorder/stop', Trigger.Request(), timeout)

        deviation = distance_to_polyline(measured, planned)
        bag = next(iter(sorted(bags.iterdir())))
        summary = {
            'plan_waypoints': len(plan.poses),
            'tool_pose_samples': int(len(measured)),
            'final_position_error_mm': float(np.linalg.norm(measured[-1] - gripper_goal) * 1e3),
            'path_deviation_rms_mm': float(np.sqrt(np.mean(deviation ** 2)) * 1e3),
            'path_deviation_max_mm': float(np.max(deviation) * 1e3),
            'bag': str(bag),
            'recorder': stopped.message,
            'messages': count_messages(bag),
        }
        # /joint_states is published at 500 Hz: the recorded rate shows what the recorder kept.
        summary['recorded_joint_states_hz'] = (
            summary['messages']['mcap'].get('/joint_states', 0)
            / max(summary['messages']['duration_s'], 1e-9))
    finally:
        client.destroy_node()
        rclpy.try_shutdown()
        summary['exit_codes'] = {node.executable: node.stop() for node in nodes}
    (output_dir / 'summary.json').write_text(json.dumps(summary, indent=2))
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--output-dir', type=Path, default=Path('out/demo'))
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='seconds to wait for each stage')
    args = parser.parse_args(argv)
    try:
        summary = run(args.output_dir, args.timeout)
    except RuntimeError as error:
        print(f'[demo] failed: {error}', file=sys.stderr)
        return 1
    print(json.dumps(summary, indent=2))
    ok = (summary['final_position_error_mm'] < 2.0
          and all(code == 0 for code in summary['exit_codes'].values()))
    print(f'[demo] {"OK" if ok else "FAILED"}: final error '
          f'{summary["final_position_error_mm"]:.2f} mm, path deviation RMS '
          f'{summary["path_deviation_rms_mm"]:.2f} mm; summary in '
          f'{args.output_dir / "summary.json"}')
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
