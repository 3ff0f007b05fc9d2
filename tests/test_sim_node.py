"""The `sim` node as its own process: lockstep fast mode, services, inputs, wrist sensor.

A scripted controller in the test process answers every state with the next command of a
fixed sequence, as the lockstep protocol (docs/SIM_BRIDGE.md) asks a controller to.
"""

import json
import time

import numpy as np
import pytest
import rclpy
from conftest import wait_until
from geometry_msgs.msg import PoseArray, PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from belt_common.kinematics import Kinematics
from belt_common.messages import time_message, time_to_nanoseconds
from belt_common.process_graph import NodeProcess
from belt_common.qos import COMMAND_QOS, LATCHED_QOS
from belt_common.service_calls import call_service, set_parameters
from belt_description.robot import load_robot_config
from belt_description.task_board import load_task_board
from sim_bridge.seating import joint_targets

COMMAND_TOPIC = '/forward_position_controller/commands'
RELIABLE_ALL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE)
HOME = load_robot_config().home
STEP_NS = 2_000_000  # the sim's 500 Hz step
PUSH_HELD_FOR = 1.0  # s the sim applies a push after its last sample, in the push test


def stamp_ns(message) -> int:
    return message.header.stamp.sec * 10 ** 9 + message.header.stamp.nanosec


class SimClient(Node):
    """Records the sim's state and, once armed, answers each state with the next command."""

    def __init__(self) -> None:
        super().__init__('sim_test_client')
        self.joint_states: list[JointState] = []
        self.belt_states: dict[int, np.ndarray] = {}
        self.wrenches: list[np.ndarray] = []
        self.truth: dict | None = None
        self.commands: np.ndarray | None = None
        self.next_ns: int | None = None
        self.answered: list[np.ndarray] = []   # joint positions of the states answered
        self.answered_ns: list[int] = []
        self._publisher = None  # created when first needed: its presence engages the lockstep
        self.human = self.create_publisher(WrenchStamped, '/human/wrench', COMMAND_QOS)
        self.create_subscription(JointState, '/joint_states', self._on_joint_state,
                                 RELIABLE_ALL)
        self.create_subscription(Vector3Stamped, '/sim/belt_state', self._on_belt, RELIABLE_ALL)
        self.create_subscription(String, '/sim/truth', self._on_truth, LATCHED_QOS)

    def listen_to_wrist(self) -> None:
        self.create_subscription(WrenchStamped, '/force_torque_sensor_broadcaster/wrench',
                                 self._on_wrench, RELIABLE_ALL)
        self.handle_forces: list[np.ndarray] = []
        self.create_subscription(
            WrenchStamped, '/handle/wrench', lambda m: self.handle_forces.append(np.array(
                [m.wrench.force.x, m.wrench.force.y, m.wrench.force.z])), RELIABLE_ALL)

    def connect_to_sim(self) -> None:
        """Until the command publisher is matched (a command sent before would be lost),
        and a moment longer for the sim's discovery to see this controller too."""
        assert wait_until(lambda: self.publisher.get_subscription_count() >= 1, 20.0, self)
        self.spin_for(0.5)

    def listen_to_held(self) -> list[int]:
        """The sim times (ns) the sim says it holds at on /sim/held, as they come."""
        held: list[int] = []
        self.create_subscription(Clock, '/sim/held',
                                 lambda m: held.append(time_to_nanoseconds(m.clock)),
                                 LATCHED_QOS)
        return held

    def _on_joint_state(self, message: JointState) -> None:
        self.joint_states.append(message)
        self._answer(message)

    @property
    def publisher(self):
        if self._publisher is None:
            self._publisher = self.create_publisher(Float64MultiArray, COMMAND_TOPIC,
                                                    COMMAND_QOS)
        return self._publisher

    def arm(self, commands: np.ndarray, start_ns: int) -> None:
        """Answer the states from `start_ns` on, one per step, including any that came
        before this call; states of other times (older, repeated) are not answered."""
        self.commands, self.next_ns = commands, start_ns
        for message in list(self.joint_states):
            self._answer(message)

    def _answer(self, message: JointState) -> None:
        if self.commands is None or stamp_ns(message) != self.next_ns:
            return
        self.next_ns += STEP_NS
        index = len(self.answered)
        if index < len(self.commands):
            self.answered.append(np.array(message.position))
            self.answered_ns.append(stamp_ns(message))
        # After the sequence: keep holding the last command, as a controller would.
        self.publisher.publish(Float64MultiArray(
            data=self.commands[min(index, len(self.commands) - 1)].tolist()))

    def _on_belt(self, message: Vector3Stamped) -> None:
        self.belt_states[stamp_ns(message)] = np.array([message.vector.x, message.vector.y,
                                                        message.vector.z])

    def _on_wrench(self, message: WrenchStamped) -> None:
        force, torque = message.wrench.force, message.wrench.torque
        self.wrenches.append(np.array([force.x, force.y, force.z, torque.x, torque.y, torque.z]))

    def _on_truth(self, message: String) -> None:
        self.truth = json.loads(message.data)

    def call(self, service_type, name: str, request, timeout: float = 20.0):
        return call_service(self, service_type, name, request, timeout)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.01)


@pytest.fixture
def client():
    rclpy.init()
    node = SimClient()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def start_sim(tmp_path, name: str, **parameters) -> NodeProcess:
    return NodeProcess('sim_bridge', 'sim', parameters,
                       log_path=tmp_path / f'{name}.log').start()


def scripted_commands(steps: int) -> np.ndarray:
    """A smooth sweep of every joint around home, 0.01 rad over `steps` steps (home holds the
    belt 40 mm above the small pulley's groove: 0.04 rad took the gripper point to 4 mm
    below the groove plane, the gripper body onto the flange)."""
    phase = np.linspace(0.0, 2.0 * np.pi, steps)[:, None]
    return HOME + 0.01 * np.sin(phase + np.arange(6))


def lockstep_episode(client: SimClient, commands: np.ndarray) -> tuple[dict, float]:
    """Reset the sim, answer every state with the next command; returns results and the
    wall time the episode took."""
    client.connect_to_sim()
    reply = client.call(Trigger, '/sim/reset', Trigger.Request())
    assert reply.success, reply.message
    began = time.monotonic()
    client.arm(commands, int(round(json.loads(reply.message)['sim_time_s'] * 1e9)))
    done = wait_until(lambda: len(client.answered) == len(commands), 60.0, client, 0.001)
    assert done, (f'answered {len(client.answered)} of {len(commands)} states, waiting for '
                  f'{client.next_ns} ns; last state seen at '
                  f'{stamp_ns(client.joint_states[-1]) if client.joint_states else None} ns')
    elapsed = time.monotonic() - began
    client.spin_for(0.2)
    belt = np.array([client.belt_states[t] for t in client.answered_ns])
    return {'positions': np.array(client.answered), 'belt': belt,
            'stamps': np.array(client.answered_ns)}, elapsed


def test_fast_mode_is_deterministic_in_lockstep(client, tmp_path):
    commands = scripted_commands(1000)
    runs = []
    for run in range(2):
        process = start_sim(tmp_path, f'fast{run}', time_mode='fast', seed=7,
                            lockstep_timeout=2.0)
        try:
            result, elapsed = lockstep_episode(client, commands)
            diagnostics = client.call(Trigger, '/sim/evaluate', Trigger.Request())
        finally:
            assert process.stop() == 0, (tmp_path / f'fast{run}.log').read_text()
        runs.append((result, elapsed, json.loads(diagnostics.message)))
        client.answered, client.answered_ns, client.next_ns = [], [], None
        client.commands, client.belt_states, client.joint_states = None, {}, []
    (first, first_wall, first_metrics), (second, second_wall, second_metrics) = runs
    # One state per step, 2 ms apart, no lockstep misses, the commands were followed.
    assert np.all(np.diff(first['stamps']) == STEP_NS)
    assert first_metrics['lockstep_misses'] == 0 and second_metrics['lockstep_misses'] == 0
    assert np.max(np.abs(first['positions'][-1] - commands[-2])) < 0.002
    # Bitwise identical joint and belt trajectories.
    assert np.array_equal(first['positions'], second['positions'])
    assert np.array_equal(first['belt'], second['belt'])
    # (How fast the lockstep runs is bench/sim.py's to measure, not a test's.)
    factor = len(commands) * 0.002 / max(first_wall, second_wall)
    print(f'fast mode in lockstep with this Python controller: {factor:.2f} x real time')


def free_running_factor(client: SimClient, seconds: float = 2.0) -> float:
    """Sim seconds per wall second from fast-mode /joint_states stamps (sim time)."""
    assert wait_until(lambda: len(client.joint_states) > 10, 20.0, client)
    first, began = stamp_ns(client.joint_states[-1]), time.monotonic()
    client.spin_for(seconds)
    return (stamp_ns(client.joint_states[-1]) - first) * 1e-9 / (time.monotonic() - began)


def test_the_seating_motion_sent_as_commands_is_judged_a_success(client, tmp_path):
    # The task's scripted motion as joint commands, one per step, in lockstep; then the
    # gripper lets go (~/grasp), the belt settles, and ~/evaluate judges it.
    kinematics, board = Kinematics(), load_task_board()
    path = board.board_seating_path()
    base_p_home = kinematics.frame_pose(HOME)[:3, 3]
    path[0] = board.base_T_board[:3, :3].T @ (base_p_home - board.base_T_board[:3, 3])
    commands, _ = joint_targets(kinematics, board.base_T_board, path, HOME,
                                board.seating_motion.speed, STEP_NS * 1e-9)
    process = start_sim(tmp_path, 'seating', time_mode='fast', lockstep_timeout=2.0)
    try:
        lockstep_episode(client, commands)
        assert client.call(SetBool, '/sim/grasp', SetBool.Request(data=False)).success
        start_ns = stamp_ns(client.joint_states[-1])
        # The client keeps answering with the goal's command: 0.6 s of sim time to settle.
        assert wait_until(lambda: stamp_ns(client.joint_states[-1]) - start_ns > 6e8, 30.0,
                          client)
        evaluation = client.call(Trigger, '/sim/evaluate', Trigger.Request())
        metrics = json.loads(evaluation.message)
    finally:
        assert process.stop() == 0, (tmp_path / 'seating.log').read_text()
        client.answered, client.answered_ns, client.next_ns = [], [], None
        client.commands, client.belt_states, client.joint_states = None, {}, []
    assert evaluation.success, metrics
    assert metrics['seated'] and metrics['released'] and metrics['lockstep_misses'] == 0
    assert metrics['peak_tension_n'] < 32.0  # the world module's run: 23.9 N


def test_services_truth_and_pulley_poses(client, tmp_path):
    process = start_sim(tmp_path, 'services', time_mode='fast', seed=3)
    poses: list[PoseArray] = []
    client.create_subscription(PoseArray, '/sim/pulley_poses', poses.append, LATCHED_QOS)
    try:
        # No controller on the command topic: fast mode free-runs instead of waiting
        # lockstep_timeout (0.05 s) for a command after every 2 ms step, which would make it
        # 0.04 x real time. (Its speed is bench/sim.py's figure: 4 x on a quiet machine.)
        factor = free_running_factor(client)
        print(f'fast mode free-running (belt on, no controller): {factor:.2f} x real time')
        assert factor > 0.2
        assert wait_until(lambda: client.truth is not None and poses, 20.0, client)
        assert client.truth['seed'] == 3
        assert client.truth['pulley_order'] == ['large', 'small']
        assert len(poses[-1].poses) == 2 and poses[-1].header.frame_id == 'base_link'
        # The target's true pose differs from nominal by the published offset.
        offset = np.hypot(*client.truth['target_offset_m'])
        assert 0.0 < offset <= 0.002
        nominal_small_x = 0.70 + 0.065
        true_small = poses[-1].poses[1].position
        assert np.hypot(true_small.x - nominal_small_x, true_small.y) == pytest.approx(
            offset, abs=1e-9)

        first = client.call(Trigger, '/sim/reset', Trigger.Request())
        again = client.call(Trigger, '/sim/reset', Trigger.Request())
        assert json.loads(first.message)['truth'] == json.loads(again.message)['truth']
        # The measured target pulley: the true small pulley, stamped with the reset's time.
        reset_ns = round(json.loads(again.message)['sim_time_s'] * 1e9)
        measured: list[PoseStamped] = []
        client.create_subscription(PoseStamped, '/sim/target_pulley', measured.append,
                                   LATCHED_QOS)
        assert wait_until(lambda: measured, 20.0, client)
        stamp = measured[-1].header.stamp
        assert abs(stamp.sec * 10 ** 9 + stamp.nanosec - reset_ns) < 1000
        assert measured[-1].header.frame_id == 'base_link'
        assert (measured[-1].pose.position.x, measured[-1].pose.position.y) == (
            pytest.approx(true_small.x, abs=1e-12), pytest.approx(true_small.y, abs=1e-12))

        evaluation = client.call(Trigger, '/sim/evaluate', Trigger.Request())
        metrics = json.loads(evaluation.message)
        assert evaluation.success is False and metrics['seated'] is False
        assert metrics['released'] is False and metrics['tension_limit_n'] == 40.0

        released = client.call(SetBool, '/sim/grasp', SetBool.Request(data=False))
        assert released.success
        after = json.loads(client.call(Trigger, '/sim/evaluate', Trigger.Request()).message)
        assert after['released'] is True
        # Free-running fast mode lets the released (stretched) belt spring away at once, so
        # grasping again is checked from a reset, where the belt is at the gripper point.
        client.call(Trigger, '/sim/reset', Trigger.Request())
        regrasp = client.call(SetBool, '/sim/grasp', SetBool.Request(data=True))
        assert regrasp.success, regrasp.message
    finally:
        assert process.stop() == 0, (tmp_path / 'services.log').read_text()


def test_the_schedule_holds_the_sim_at_its_step_and_says_so_once_on_sim_held(client,
                                                                             tmp_path):
    process = start_sim(tmp_path, 'held', time_mode='fast', seed=3)
    held = client.listen_to_held()
    try:
        assert wait_until(lambda: client.joint_states, 20.0, client)
        # Free-running (no controller): a hold 10 s of sim time after the newest state heard
        # (the sim runs at several times real time, and the first parameter call waits for
        # the service to be discovered: a hold 1 s ahead was once passed before it was set),
        # then one 0.5 s after a reset (which waits a second for a controller first). Each
        # is said once, at the first step at or after its time, and nothing is stepped
        # after it.
        hold_ats = [stamp_ns(client.joint_states[-1]) + 10_000_000_000]
        for number in (1, 2):
            if number == 2:
                reset = client.call(Trigger, '/sim/reset', Trigger.Request())
                hold_ats.append(round(json.loads(reset.message)['sim_time_s'] * 1e9)
                                + 500_000_000)
            results = set_parameters(client, 'sim', {'schedule.hold_at': hold_ats[-1] * 1e-9},
                                     timeout=10.0)
            assert results[0].successful, results[0].reason
            assert wait_until(lambda: len(held) == number, 60.0, client), (held, hold_ats)
            client.spin_for(0.5)
            assert len(held) == number
            assert 0 <= held[-1] - hold_ats[-1] < STEP_NS and held[-1] % STEP_NS == 0
            assert stamp_ns(client.joint_states[-1]) == held[-1]
    finally:
        assert process.stop() == 0, (tmp_path / 'held.log').read_text()


def test_held_until_reset_the_sim_takes_no_step_before_the_first_reset(client, tmp_path):
    process = start_sim(tmp_path, 'held_until_reset', time_mode='fast', seed=3,
                        hold_until_reset=True, lockstep_timeout=2.0)
    held = client.listen_to_held()
    try:
        # No controller yet: the start state is offered (again each second), nothing steps,
        # and the sim neither holds nor free-runs.
        assert wait_until(lambda: client.joint_states, 20.0, client)
        client.spin_for(1.5)
        assert {stamp_ns(m) for m in client.joint_states} == {0} and held == []
        # A controller answers it (once its command publisher is matched: a command sent
        # before would be lost): in lockstep, the sim holds at 0 and publishes nothing more.
        client.connect_to_sim()
        client.arm(np.array([HOME]), 0)
        assert wait_until(lambda: held, 20.0, client)
        assert held == [0] and client.answered_ns == [0]
        offered = len(client.joint_states)
        client.spin_for(0.5)
        assert len(client.joint_states) == offered
        # The first reset: its state one step on, and the lockstep from there (the start's
        # answers over first, so that the reset state is answered once).
        client.commands, client.answered, client.answered_ns = None, [], []
        reset = json.loads(client.call(Trigger, '/sim/reset', Trigger.Request()).message)
        assert reset['sim_time_s'] == pytest.approx(STEP_NS * 1e-9)
        client.arm(np.array([HOME] * 100), STEP_NS)
        assert wait_until(lambda: len(client.answered) == 100, 30.0, client, 0.001)
        assert client.answered_ns == [STEP_NS * (k + 1) for k in range(100)]
        assert held == [0]
        evaluation = json.loads(client.call(Trigger, '/sim/evaluate', Trigger.Request()).message)
        assert evaluation['lockstep_misses'] == 0
    finally:
        assert process.stop() == 0, (tmp_path / 'held_until_reset.log').read_text()


def test_a_reset_before_the_start_is_answered_is_the_state_waited_on(client, tmp_path):
    process = start_sim(tmp_path, 'reset_in_handshake', time_mode='fast', seed=3,
                        hold_until_reset=True, lockstep_timeout=2.0)
    held = client.listen_to_held()
    try:
        assert wait_until(lambda: client.joint_states, 20.0, client)  # the start state
        client.connect_to_sim()
        # Reset before anyone answered the start state: the reset's state goes out at once
        # (not the start's again), is the one waited on, and the lockstep runs from it.
        reset = json.loads(client.call(Trigger, '/sim/reset', Trigger.Request()).message)
        reset_ns = round(reset['sim_time_s'] * 1e9)
        assert wait_until(lambda: stamp_ns(client.joint_states[-1]) == reset_ns, 10.0, client)
        client.arm(np.array([HOME] * 50), reset_ns)
        assert wait_until(lambda: len(client.answered) == 50, 30.0, client, 0.001)
        assert client.answered_ns == [reset_ns + STEP_NS * k for k in range(50)]
        assert held == []  # it never held: the reset came first
    finally:
        assert process.stop() == 0, (tmp_path / 'reset_in_handshake.log').read_text()


def test_a_push_stamped_before_a_reset_is_not_applied_after_it(client, tmp_path):
    # A pusher acts on a tick once it sees a later state, so its last push of an episode
    # goes out after the reset; due after it (its stamp + human_delay), it used to land in
    # the new episode or not by the middleware's timing: a bench's episode once differed.
    handle: dict[int, float] = {}  # the handle's sensor, which reads the push alone: x (N)
    client.create_subscription(
        WrenchStamped, '/handle/wrench',
        lambda m: handle.__setitem__(stamp_ns(m), m.wrench.force.x), RELIABLE_ALL)
    process = start_sim(tmp_path, 'stale_push', time_mode='fast', seed=3, with_belt=False,
                        lockstep_timeout=2.0, human_delay=0.03)
    delay_ns, steps = 30_000_000, 80

    def episode(push_stamps) -> dict[int, float]:
        """Reset; 10 N pushes stamped `push_stamps` (ns after the reset's state) sent, in
        order, before the first command; the handle's readings by ns after the reset."""
        reset = json.loads(client.call(Trigger, '/sim/reset', Trigger.Request()).message)
        reset_ns = round(reset['sim_time_s'] * 1e9)
        for offset in push_stamps:
            push = WrenchStamped()
            push.header.frame_id = 'base_link'
            push.header.stamp = time_message(reset_ns + offset)
            push.wrench.force.x = 10.0
            client.human.publish(push)
        client.spin_for(0.5)  # delivered before the first step
        client.answered, client.answered_ns = [], []
        client.arm(np.array([HOME] * steps), reset_ns)
        assert wait_until(lambda: len(client.answered) == steps, 30.0, client, 0.001)
        client.spin_for(0.2)
        return {t - reset_ns: handle[t] for t in client.answered_ns}

    def mean(readings: dict[int, float], after_ns: int, until_ns: int) -> float:
        window = [x for t, x in readings.items() if after_ns < t <= until_ns]
        assert len(window) >= 10
        return float(np.mean(window))

    try:
        assert wait_until(lambda: client.joint_states, 20.0, client)
        assert wait_until(lambda: client.human.get_subscription_count() >= 1, 20.0, client)
        client.connect_to_sim()
        # One step before the reset's state: the episode before's, dropped; the push after
        # it (delivered in order: so the first had come) applies from its due time on.
        stale = episode([-STEP_NS, 60_000_000])
        # At the reset's state and after: applied from the first one's due step on.
        own = episode(list(range(0, 60_000_000, 10_000_000)))
        noise = 0.5  # N: the handle's sensor noise is 0.5 N a sample
        assert abs(mean(stale, delay_ns - STEP_NS, 90_000_000)) < noise
        assert mean(stale, 90_000_000, 160_000_000) == pytest.approx(10.0, abs=noise)
        assert abs(mean(own, 0, delay_ns - STEP_NS)) < noise
        assert mean(own, delay_ns, 90_000_000) == pytest.approx(10.0, abs=noise)
    finally:
        assert process.stop() == 0, (tmp_path / 'stale_push.log').read_text()


def test_bad_commands_are_refused_and_a_push_reads_on_the_wrist(client, tmp_path):
    client.listen_to_wrist()
    # A push held for a second after its last sample: this test is about what the wrist
    # reads, and a test process starved of the CPU for more than the default 0.1 s between
    # its samples (a CI run under load) let the push lapse for part of the window (7.8 N).
    process = start_sim(tmp_path, 'realtime', time_mode='real_time', with_belt=False,
                        human_wrench_timeout=PUSH_HELD_FOR)
    try:
        assert wait_until(lambda: len(client.joint_states) > 100, 20.0, client)
        held = np.array(client.joint_states[-1].position)
        for bad in ([0.0] * 5, [float('nan')] * 6, list(HOME + [0.0, 0.0, 7.0, 0, 0, 0])):
            client.publisher.publish(Float64MultiArray(data=bad))
            client.spin_for(0.2)
        client.spin_for(0.3)
        assert process.running()
        assert np.max(np.abs(np.array(client.joint_states[-1].position) - held)) < 1e-4
        log = (tmp_path / 'realtime.log').read_text()
        assert 'ignoring command' in log and 'Traceback' not in log

        # A 10 N push along base x: the wrist sensor reads it (tool frame), within noise.
        client.wrenches.clear()
        client.spin_for(1.0)
        before = np.mean(client.wrenches, axis=0)
        push = WrenchStamped()
        push.header.frame_id = 'base_link'
        push.wrench.force.x = 10.0
        client.wrenches.clear()
        client.handle_forces.clear()
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            client.human.publish(push)
            client.spin_for(0.02)
        during = np.mean(client.wrenches[len(client.wrenches) // 3:], axis=0)
        # At home tool z points down and tool x along base -y... whatever the pose, the
        # push expressed in tool axes has the same magnitude.
        change = during[:3] - before[:3]
        assert np.linalg.norm(change) == pytest.approx(10.0, abs=0.6)
        # The guidance handle's sensor reads the push alone, in base axes (0.5 N noise).
        handle = np.mean(client.handle_forces[len(client.handle_forces) // 3:], axis=0)
        assert np.allclose(handle, [10.0, 0.0, 0.0], atol=0.2), handle
        client.spin_for(PUSH_HELD_FOR + 0.5)  # the push has gone stale
        client.wrenches.clear()
        client.spin_for(1.0)
        after = np.mean(client.wrenches, axis=0)
        assert np.linalg.norm(after[:3] - before[:3]) < 0.6
    finally:
        assert process.stop() == 0, (tmp_path / 'realtime.log').read_text()
