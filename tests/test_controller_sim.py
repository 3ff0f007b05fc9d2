"""The hybrid controller on the simulated UR10e, through the real graph (separate processes).

Tracking, admittance to a push, force regulation in contact with the board, and the
simulated operator's correction. The belt is off in these runs: they test the controller,
and the belt's pull would be one more external force (its own tests are in test_sim_node).
"""

import json
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Duration
from conftest import wait_until
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bc_policy.metrics import distance_to_polyline
from belt_common.joint_path import JointPath
from belt_common.kinematics import IkOptions, Kinematics
from belt_common.messages import joint_path_to_message, time_to_nanoseconds
from belt_common.process_graph import NodeProcess
from belt_common.qos import LATCHED_QOS, STATE_PUBLISHER_QOS, STATE_SUBSCRIBER_QOS
from belt_common.service_calls import call_service, set_parameters
from belt_description.task_board import load_task_board
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.planner_config import load_planner_params

REFERENCE_TOPIC = '/controller_test/reference'
GRIPPER_MASS = 0.5  # kg below the wrist sensor (URDF gripper_link)
STEP_NS = 2_000_000  # the sim's 500 Hz step: one joint state each


class Robot:
    """What the test sees of the simulated robot: joint states and the wrist wrench."""

    def __init__(self, node):
        self.node = node
        self.kinematics = Kinematics()
        self.names = list(self.kinematics.config.joint_names)
        self.states: list[tuple[float, np.ndarray]] = []
        self.state_stamps: list[int] = []  # ns, the sim's stamp of each of self.states
        self.wrenches: list[tuple[int, np.ndarray]] = []  # (the sim's stamp ns, force)
        # Every state, reliably, as a recorder hears them: a test process starved of the CPU
        # (a CI run under load) must still have the states of the last moments.
        node.create_subscription(JointState, '/joint_states', self._on_state,
                                 STATE_PUBLISHER_QOS)
        node.create_subscription(WrenchStamped, '/force_torque_sensor_broadcaster/wrench',
                                 self._on_wrench, STATE_PUBLISHER_QOS)
        self.reference = node.create_publisher(JointTrajectory, REFERENCE_TOPIC, LATCHED_QOS)

    def _on_state(self, message):
        order = [list(message.name).index(name) for name in self.names]
        self.states.append((time.monotonic(), np.array(message.position)[order]))
        self.state_stamps.append(time_to_nanoseconds(message.header.stamp))

    def _on_wrench(self, message):
        f = message.wrench.force
        self.wrenches.append((time_to_nanoseconds(message.header.stamp),
                              np.array([f.x, f.y, f.z])))

    def spin(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.01)

    def wait_for_state(self, timeout=30.0):
        deadline = time.monotonic() + timeout
        while not self.states and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.1)
        assert self.states, 'the simulator never published /joint_states'

    def recent_tool_positions(self, seconds):
        """The tool's positions over the last `seconds` before the newest state, by the sim's
        stamps: never empty, however late the test process heard them."""
        newest = self.state_stamps[-1]
        return np.array([self.kinematics.frame_pose(q)[:3, 3]
                         for stamp, (_, q) in zip(self.state_stamps, self.states)
                         if stamp > newest - seconds * 1e9])

    def hold_at(self, q, seconds=60.0):
        self.reference.publish(joint_path_message([0.0, seconds], [q, q], self.names))


def joint_path_message(times, positions, names):
    message = JointTrajectory(joint_names=names)
    for t, q in zip(times, positions):
        message.points.append(JointTrajectoryPoint(
            positions=[float(v) for v in q],
            time_from_start=Duration(sec=int(t), nanosec=int(round(t % 1 * 1e9)))))
    return message


@pytest.fixture
def graph(request, ros_node, tmp_path):
    """Start the sim and the controller (extra parameters from the test's marker)."""
    marker = request.node.get_closest_marker('graph')
    sim_parameters, controller_parameters, extra = (marker.args if marker else ({}, {}, []))
    nodes = [NodeProcess('sim_bridge', 'sim', {'with_belt': False, **sim_parameters},
                         log_path=tmp_path / 'sim.log'),
             NodeProcess('hybrid_controller', 'hybrid_controller',
                         {'topics.reference': REFERENCE_TOPIC, **controller_parameters},
                         log_path=tmp_path / 'controller.log')]
    nodes += [NodeProcess(*spec, log_path=tmp_path / f'{spec[1]}.log') for spec in extra]
    for node in nodes:
        node.start()
    robot = Robot(ros_node)
    robot.wait_for_state()
    yield robot, tmp_path
    codes = [node.stop() for node in nodes]
    assert codes == [0] * len(nodes), [(n.executable, c) for n, c in zip(nodes, codes)]


# In the fast lockstep on sim time, and waited for by the sim's stamps: on the wall clock a
# controller starved of the CPU holds on stale joint states, and a test process behind on
# the states judges an older one the last (a CI run: 3.8 mm from the goal, the controller
# held once on a state 10.3 ms old).
@pytest.mark.graph({'time_mode': 'fast', 'lockstep_timeout': 2.0}, {'use_sim_time': True}, [])
def test_the_tool_tracks_a_planned_path_with_no_push(graph):
    robot, logs = graph
    planner = OfflinePlanner(load_planner_params())
    plan = planner.plan(planner.kinematics.config.home)
    assert plan.success
    robot.spin(1.0)
    published_ns = robot.state_stamps[-1]
    robot.reference.publish(joint_path_to_message(plan.path, tuple(robot.names)))
    deadline = time.monotonic() + 120.0  # in lockstep on a slow machine
    while robot.state_stamps[-1] < published_ns + int((plan.path.duration + 3.0) * 1e9):
        robot.spin(0.2)
        assert time.monotonic() < deadline, 'sim time stopped advancing'
    measured = np.array([robot.kinematics.frame_pose(q)[:3, 3] for stamp, (_, q)
                         in zip(robot.state_stamps, robot.states) if stamp >= published_ns])
    planned = plan.gripper_poses[:, :3, 3]
    deviation = distance_to_polyline(measured, planned)
    # The last half second's mean: the admittance jitters with the sensor's 2 N of noise.
    final = robot.recent_tool_positions(0.5).mean(axis=0)
    assert np.linalg.norm(final - planned[-1]) < 2e-3, (logs / 'controller.log').read_text()
    assert np.sqrt(np.mean(deviation ** 2)) < 2e-3
    # It did travel the path (start to goal: 41 mm).
    assert np.linalg.norm(measured[0] - planned[-1]) > 0.03


# The push held half a second after its last sample (default 0.1 s): a test process starved
# of the CPU for longer between samples would let it lapse, and the tool spring back, midway.
@pytest.mark.graph({'human_wrench_timeout': 0.5},
                   {'admittance.stiffness': [500.0, 1000.0, 2000.0]}, [])
def test_a_10_N_push_moves_the_tool_by_the_admittance_prediction(graph, ros_node):
    robot, logs = graph
    home = robot.kinematics.config.home
    push = ros_node.create_publisher(WrenchStamped, '/human/wrench', STATE_PUBLISHER_QOS)
    following = []
    ros_node.create_subscription(Vector3Stamped, '/hybrid_controller/correction',
                                 following.append, STATE_SUBSCRIBER_QOS)
    robot.hold_at(home)
    deadline = time.monotonic() + 20.0
    while (push.get_subscription_count() == 0 or not following) and time.monotonic() < deadline:
        robot.spin(0.1)
    assert push.get_subscription_count() > 0, 'the sim never subscribed to /human/wrench'
    # The controller publishes its correction only while it follows the reference.
    assert following, (logs / 'controller.log').read_text()
    robot.spin(2.0)
    before = robot.recent_tool_positions(0.5).mean(axis=0)
    for axis, stiffness in ((0, 500.0), (1, 1000.0)):
        message = WrenchStamped()
        message.header.frame_id = 'base_link'
        force = np.zeros(3)
        force[axis] = 10.0
        message.wrench.force.x, message.wrench.force.y, message.wrench.force.z = force
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            message.header.stamp = ros_node.get_clock().now().to_msg()
            push.publish(message)
            robot.spin(0.01)
        pushed = robot.recent_tool_positions(0.5).mean(axis=0)
        moved = pushed - before
        assert moved[axis] == pytest.approx(10.0 / stiffness, rel=0.10), \
            (axis, moved, (logs / 'controller.log').read_text()[-2000:])
        robot.spin(3.5)  # let go: the push lapses, the tool springs back
        before_next = robot.recent_tool_positions(0.5).mean(axis=0)
        assert np.linalg.norm(before_next - before) < 1.5e-3


# In the fast lockstep on sim time: in real time a starved controller holds (stale joint
# states) and each stall shows in the force (a CI run: one window 1.1 N off; this machine
# unloaded: 5.9 and 9.8 N), so what was tested was the machine's load, not the force axis.
@pytest.mark.graph({'time_mode': 'fast', 'lockstep_timeout': 2.0}, {'use_sim_time': True}, [])
def test_a_force_axis_in_contact_with_the_board_settles_at_its_setpoint(graph, ros_node):
    robot, logs = graph
    kinematics, board = robot.kinematics, load_task_board()
    # Over the plate, clear of both pulleys, the gripper body (whose end is 10 mm above the
    # gripper point) 3 mm above the surface: the force axis takes it the rest of the way.
    target = kinematics.frame_pose(kinematics.config.home)
    target[:3, 3] = board.base_T_board[:3, 3] + [0.0, 0.06, -0.007]
    above = target.copy()
    above[2, 3] += 0.08  # come down from straight above, clear of the pulleys' flanges
    q_above = kinematics.solve_ik(above, kinematics.config.home, options=IkOptions(restarts=8)).q
    q = kinematics.solve_ik(target, q_above).q
    robot.spin(1.0)
    start = robot.states[-1][1]
    robot.reference.publish(joint_path_message([0.0, 3.0, 6.0, 60.0],
                                               [start, q_above, q, q], robot.names))
    deadline = time.monotonic() + 120.0  # 6 s of path, in lockstep on a slow machine
    while time.monotonic() < deadline:
        robot.spin(0.2)
        # The newest state, however old.
        newest = kinematics.frame_pose(robot.states[-1][1])[:3, 3]
        if np.linalg.norm(newest - target[:3, 3]) < 1e-3:
            break
    # There, z becomes a force axis: press on the plate with 8 N, for 8 s of sim time.
    results = set_parameters(ros_node, 'hybrid_controller', {
        'task.selection': [1, 1, 0], 'task.force_setpoint': [0.0, 0.0, 8.0]})
    assert [result.successful for result in results] == [True, True]
    switched = robot.state_stamps[-1]
    deadline = time.monotonic() + 120.0
    while robot.state_stamps[-1] < switched + 8_000_000_000 and time.monotonic() < deadline:
        robot.spin(0.2)
    assert robot.state_stamps[-1] >= switched + 8_000_000_000, 'the lockstep stalled'
    # The last 2 s by the sim's stamps, every reading of them (heard reliably), in 0.2 s
    # windows by stamp: a test process starved of the CPU lost best-effort readings, and a
    # sim starved of it publishes fewer (679 in 2 s beside a busy loop); windows of 100
    # readings then spanned more time, and fewer of them (6) made one stray window fail.
    newest = robot.wrenches[-1][0]
    recent = [(stamp, f) for stamp, f in robot.wrenches if stamp > newest - 2_000_000_000]
    # The sensor reads the gripper's weight too; what the plate pushes up with is the rest.
    base_R_tool = kinematics.frame_pose(robot.states[-1][1])[:3, :3]
    up = np.array([(base_R_tool @ f)[2] for _, f in recent]) + GRIPPER_MASS * 9.81
    window = np.array([(newest - stamp) // 200_000_000 for stamp, _ in recent])
    windows = np.array([up[window == i].mean() for i in range(10) if np.any(window == i)])
    assert len(windows) >= 9, window
    # Settled: on average at the set-point, and its 0.2 s means within 1 N of it (the sensor
    # has 2 N of noise; a load-induced stall of this shared machine may add one stray window).
    assert abs(up.mean() - 8.0) < 0.5, (up.mean(), (logs / 'controller.log').read_text())
    assert np.mean(np.abs(windows - 8.0) < 1.0) >= 0.85, windows
    assert np.all(np.abs(windows - 8.0) < 2.0), windows
    tool = robot.recent_tool_positions(2.0)
    # It went down onto the plate (Bullet keeps about 1 mm of contact margin).
    assert tool[:, 2].mean() < board.base_T_board[2, 3] - 0.0085


OPERATOR_INPUTS = ('/hybrid_controller/tool_pose', '/hybrid_controller/correction',
                   '/sim/belt_state')


def operator_inputs(node) -> int:
    """How many of OPERATOR_INPUTS the simulated_operator subscribes to."""
    return sum(any(info.node_name == 'simulated_operator'
                   for info in node.get_subscriptions_info_by_topic(topic))
               for topic in OPERATOR_INPUTS)


@pytest.mark.graph({'seed': 5, 'target_offset_radius': 0.008}, {},
                   [('hybrid_controller', 'simulated_operator', {'intention': 'offset'})])
def test_the_operator_corrects_the_path_by_what_it_intends(graph, ros_node):
    robot, logs = graph
    corrections, intended = [], []
    ros_node.create_subscription(
        Vector3Stamped, '/hybrid_controller/correction',
        lambda m: corrections.append((time_to_nanoseconds(m.header.stamp),
                                      [m.vector.x, m.vector.y, m.vector.z])),
        STATE_SUBSCRIBER_QOS)
    ros_node.create_subscription(
        Vector3Stamped, '/simulated_operator/intended_correction',
        lambda m: intended.append((time_to_nanoseconds(m.header.stamp),
                                   [m.vector.x, m.vector.y, m.vector.z])),
        STATE_SUBSCRIBER_QOS)
    # Disabled, the person hears none of the 500 Hz inputs; enabled again, all three, and
    # corrects as below.
    assert wait_until(lambda: operator_inputs(ros_node) == 3, 10.0, ros_node)
    for enabled, inputs in ((False, 0), (True, 3)):
        results = set_parameters(ros_node, 'simulated_operator', {'enabled': enabled}, timeout=10.0)
        assert results[0].successful, results[0].reason
        assert wait_until(lambda: operator_inputs(ros_node) == inputs, 10.0, ros_node), \
            (enabled, operator_inputs(ros_node))
    planner = OfflinePlanner(load_planner_params())
    plan = planner.plan(planner.kinematics.config.home)
    robot.spin(2.0)  # the operator has the truth
    robot.reference.publish(joint_path_to_message(plan.path, tuple(robot.names)))
    robot.spin(plan.path.duration + 3.0)
    assert len(intended) > 100, (logs / 'simulated_operator.log').read_text()
    stamps = np.array([t for t, _ in corrections])
    measured = np.array([v for _, v in corrections])
    wanted_at = np.array([t for t, _ in intended])
    wanted = np.array([v for _, v in intended])
    # Each intention against the controller's correction at the same moment.
    nearest = np.clip(np.searchsorted(stamps, wanted_at), 0, len(stamps) - 1)
    error = np.linalg.norm(measured[nearest] - wanted, axis=1)
    assert np.linalg.norm(wanted[-1]) > 3e-3  # the truth's offset is worth correcting
    assert np.sqrt(np.mean(error ** 2)) < 3e-3
    assert np.linalg.norm(measured[nearest[-1]] - wanted[-1]) < 3e-3


def test_in_fast_mode_the_controller_steps_in_lockstep_on_sim_time(ros_node, tmp_path):
    """Sim `time_mode: fast` and the controller on `use_sim_time`: one command per state; a
    trajectory stamped ahead starts at its stamp, in sim time."""
    planner = OfflinePlanner(load_planner_params())
    plan = planner.plan(planner.kinematics.config.home)
    nodes = [NodeProcess('sim_bridge', 'sim', {'with_belt': False, 'time_mode': 'fast',
                                               'lockstep_timeout': 1.0},
                         log_path=tmp_path / 'sim.log'),
             NodeProcess('hybrid_controller', 'hybrid_controller',
                         # Stiffer than default: this is about stepping, not compliance.
                         {'topics.reference': REFERENCE_TOPIC, 'use_sim_time': True,
                          'admittance.stiffness': [2000.0, 2000.0, 2000.0]},
                         log_path=tmp_path / 'controller.log')]
    for node in nodes:
        node.start()
    try:
        robot = Robot(ros_node)
        stamps, positions = [], []

        def on_state(message):
            stamps.append(time_to_nanoseconds(message.header.stamp))
            positions.append(np.array(message.position)[[list(message.name).index(name)
                                                         for name in robot.names]])
        # Every state, reliably, as a recorder hears them: a best-effort subscription in a
        # test process starved of the CPU (a CI run under load) lost a stretch around the
        # path's middle, and the nearest state left was 9 mm along the path from it.
        ros_node.create_subscription(JointState, '/joint_states', on_state,
                                     STATE_PUBLISHER_QOS)
        robot.wait_for_state()
        # The reference under test goes over a pair known to be matched at both ends: matched
        # late (discovery in a loaded CI run), a latched reference arrives after its stamp and
        # starts at once, late, by the design of a stamp in the past. The publisher seeing the
        # controller is one end only (CI: a reference stamped 2 s ahead still came late), so
        # first a probe the controller takes: hold where the arm stands, from now.
        controller_log = tmp_path / 'controller.log'

        def references_taken():
            return [line for line in controller_log.read_text().splitlines()
                    if 'new reference' in line]
        start = plan.path.positions[0]
        hold = JointPath(np.array([0.0, 0.5]), np.array([start, start]))
        robot.reference.publish(joint_path_to_message(hold, tuple(robot.names)))
        assert wait_until(lambda: len(references_taken()) == 1, 30.0, ros_node), \
            'the controller never took the probe'
        started_wall = time.monotonic()
        first_stamp = stamps[-1]
        start_ns = first_stamp + 2_000_000_000  # two seconds of sim time ahead
        trajectory = joint_path_to_message(plan.path, tuple(robot.names))
        trajectory.header.stamp.sec, trajectory.header.stamp.nanosec = divmod(start_ns, 10 ** 9)
        robot.reference.publish(trajectory)
        goal = plan.gripper_poses[-1][:3, 3]
        # Until the sim has run two seconds past the path's end (it starts two seconds in),
        # in sim time.
        deadline = time.monotonic() + 120.0
        while (stamps[-1] - first_stamp) * 1e-9 < plan.path.duration + 4.0:
            robot.spin(0.2)
            assert time.monotonic() < deadline, 'sim time stopped advancing'
        wall = time.monotonic() - started_wall
        diagnostics = (tmp_path / 'sim.log').read_text()
        steps = np.diff(stamps)
        assert np.all(steps == STEP_NS), f'states missed: steps of {sorted(set(steps))} ns'
        tool = {s: robot.kinematics.frame_pose(q)[:3, 3] for s, q in zip(stamps, positions)}
        # The mean of the last half second of sim time: the admittance jitters with the
        # sensor's 2 N of noise.
        final = np.mean([p for s, p in tool.items() if s > stamps[-1] - 500_000_000], axis=0)
        before = [p for s, p in tool.items() if start_ns - 200_000_000 <= s < start_ns]
        moved_ns = next((s for s, p in tool.items() if np.linalg.norm(p - before[0]) > 5e-4),
                        None)
        moved = ('never moved' if moved_ns is None else
                 f'moved {(moved_ns - start_ns) * 1e-9:+.3f} s after the stamp')
        taken = references_taken()[1:]  # after the probe
        assert np.linalg.norm(final - goal) < 2e-3, \
            (f'{np.linalg.norm(final - goal) * 1e3:.1f} mm from the goal; {moved}; {taken}; '
             + controller_log.read_text()[-3000:])
        # Held at the start until the stamp; half way along the path half the path's
        # duration after it (started a second early or late, the tool would be 10 mm off).
        assert np.max(np.linalg.norm(np.array(before) - before[0], axis=1)) < 2e-4
        assert len(taken) == 1 and 'starting at' in taken[0], taken  # before its stamp
        half = start_ns + int(plan.path.duration / 2 * 1e9)
        at_half = tool[min(tool, key=lambda s: abs(s - half))]
        middle = planner.kinematics.frame_pose(plan.path.sample(plan.path.duration / 2))
        assert np.linalg.norm(at_half - middle[:3, 3]) < 5e-3, f'{moved}; {taken[0]}'
        simulated = (stamps[-1] - first_stamp) * 1e-9
        print(f'lockstep: {simulated:.1f} s simulated in {wall:.1f} s wall '
              f'({simulated / wall:.2f} x real time)')
    finally:
        codes = [node.stop() for node in nodes]
    assert codes == [0, 0], diagnostics[-2000:]


def test_a_sim_held_until_reset_pairs_with_a_controller_that_starts_after_it(ros_node,
                                                                            tmp_path):
    """`hold_until_reset`: the sim offers its start state and holds once the controller has
    answered it; a controller started after the first offer gets it offered again, wrench
    and all (with the joint state alone it held for want of a wrench), and the first reset's
    state is answered in lockstep."""
    held: list[int] = []
    ros_node.create_subscription(Clock, '/sim/held',
                                 lambda m: held.append(time_to_nanoseconds(m.clock)),
                                 LATCHED_QOS)
    sim = NodeProcess('sim_bridge', 'sim', {'with_belt': False, 'time_mode': 'fast',
                                            'lockstep_timeout': 2.0, 'hold_until_reset': True},
                      log_path=tmp_path / 'sim.log').start()
    controller = NodeProcess('hybrid_controller', 'hybrid_controller',
                             {'topics.reference': REFERENCE_TOPIC, 'use_sim_time': True},
                             log_path=tmp_path / 'controller.log')
    try:
        robot = Robot(ros_node)
        robot.wait_for_state()  # the start state offered, before any controller
        assert robot.state_stamps[0] == 0 and held == []
        controller.start()
        assert wait_until(lambda: held, 60.0, ros_node), (tmp_path / 'controller.log').read_text()
        assert held == [0] and set(robot.state_stamps) == {0}
        reset = call_service(ros_node, Trigger, '/sim/reset', Trigger.Request(), 20.0)
        assert reset.success, reset.message
        # In lockstep from the reset's state on: a step for each command, none missed.
        assert wait_until(lambda: robot.state_stamps[-1] >= 200 * STEP_NS, 60.0, ros_node)
        after = [s for s in robot.state_stamps if s > 0]
        assert after[0] == STEP_NS and np.all(np.diff(np.unique(after)) == STEP_NS)
        evaluation = json.loads(call_service(ros_node, Trigger, '/sim/evaluate',
                                             Trigger.Request(), 20.0).message)
        assert evaluation['lockstep_misses'] == 0
    finally:
        codes = [controller.stop() if controller.process else 0, sim.stop()]
        assert codes == [0, 0], (tmp_path / 'sim.log').read_text()
