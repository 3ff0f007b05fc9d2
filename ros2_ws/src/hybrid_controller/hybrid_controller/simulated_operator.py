"""Node `simulated_operator`: the simulated person who corrects the path by pushing the tool.

It reads the simulator's truth (`/sim/truth`, for the target pulley's real offset), the
measured tool pose, the controller's live correction (so it sees the reference as tool
minus correction) and the path the controller follows (`topics.reference`, nav_msgs/Path,
for its duration: the person keeps pace with it), and publishes the push on `/human/wrench`
(WrenchStamped, base frame), which the simulator applies to the tool; what the person
intends is published on `~/intended_correction` (Vector3Stamped) for evaluation. What they
want (`intention`: `correcting`, the path corrected onto what works on the real board,
easing off when the belt's tension, read from `/sim/belt_state`, nears its limit;
`seating`, the task's whole seating motion round the real pulley; or `offset`, the path
shifted onto the real pulley near it) and the person's dynamics are in
`operator_model.py`. It only pushes while the controller is following (a correction
within `stale_after`) and the parameter `enabled` is true; otherwise it pushes nothing (a
zero push: hands off). Disabled, it does not even listen: the 500 Hz tool pose, correction
and belt state are heard from when it is enabled (a reset's 2 s before a reference starts
are ample for the subscriptions to match), so a cell's uncorrected episodes do not pay for
a person who keeps their hands off, and the fast lockstep does not wait for their pushes.
Those three inputs are taken by a thread of the node's own (`belt_common.inbox`), which
also acts and pushes on sim time; the executor keeps the truth, the reference, the
parameters and the wall clock's timer (the executor would wake for each of the 1500 samples
a second of sim time). The thread takes them as CDR bytes, and the push and intended
correction go out so (`belt_common.serialized`), without rclpy's message objects.

On the wall clock it acts `rate_hz` times a second on the newest of what it sees. On sim
time (`use_sim_time`, the simulator's fast lockstep) it acts at every tick of
1/`rate_hz` s of the samples' own stamps, on the tool pose, correction and tension of that
tick (the ticks counted from the followed reference's start stamp), once a tool pose
TICK_LAG later shows the tick has passed (the controller's correction of the tick went out
rounds of the lockstep before), and stamps its push with the tick:
what the person does at a sim time is then the same however fast each process runs, and
the sim, which applies a push `human_delay` after its stamp, waits for it. It never reads
its node clock there, so it does not hear /clock either.
"""

from __future__ import annotations

import json
import threading

import numpy as np
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Path
from std_msgs.msg import String

from belt_common.answering_node import AnsweringNode
from belt_common.inbox import Inbox
from belt_common.messages import time_to_nanoseconds
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.qos import LATCHED_QOS, LOCKSTEP_QOS, STATE_PUBLISHER_QOS, STATE_SUBSCRIBER_QOS
from belt_common.serialized import (
    DecodeError,
    StampedWriter,
    read_stamped,
)
from belt_description.task_board import load_task_board
from hybrid_controller.operator_config import NODE, PACKAGE, checked, operator_settings
from hybrid_controller.operator_model import (
    CorrectingIntention,
    OffsetIntention,
    SeatingIntention,
    SimulatedOperator,
)

TRUTH_TOPIC = '/sim/truth'
BELT_STATE_TOPIC = '/sim/belt_state'
TOOL_POSE_TOPIC = '/hybrid_controller/tool_pose'
CORRECTION_TOPIC = '/hybrid_controller/correction'
PUSH_FRAME = 'base_link'
KEPT_SAMPLES = 200  # per input on sim time: far more than a tick's worth
# ns of sim time a tick waits for: the tool pose of the tick comes before its correction (on
# another topic, in either order), so a tick acted at on the next tool pose could miss it.
# The sim's human_delay must cover the tick period, this and one step (10 + 10 + 2 ms).
TICK_LAG_NS = 10_000_000


class StampedSamples:
    """A sim-time input's recent samples by stamp (they come in stamp order)."""

    def __init__(self) -> None:
        self._samples: dict[int, np.ndarray | float] = {}

    def add(self, stamp_ns: int, value) -> None:
        self._samples[stamp_ns] = value
        if len(self._samples) > KEPT_SAMPLES:
            del self._samples[next(iter(self._samples))]

    def clear(self) -> None:
        self._samples.clear()

    def newest_at(self, stamp_ns: int):
        """(stamp, value) of the newest sample stamped at or before `stamp_ns`, or None."""
        stamps = [stamp for stamp in self._samples if stamp <= stamp_ns]
        if not stamps:
            return None
        return max(stamps), self._samples[max(stamps)]


class OperatorNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__(NODE)
        # The inputs' thread and the executor's callbacks share the person's state.
        self._state_lock = threading.Lock()
        self._inputs = Inbox(self)
        self._listening = False
        self._stop = threading.Event()
        self.parameters = NodeParameters(self, PACKAGE, NODE, checked,
                                         apply=lambda _: self._inputs.wake())
        config = self.parameters.config
        self.intention_kind = config.intention
        self.board = load_task_board()
        self._reference_duration: float | None = None
        self._following_since: int | None = None  # ns on the node's clock
        self.base_p_groove = self.board.base_T_pulley(self.board.target)[:3, 3]
        self._settings = operator_settings(config)
        self.operator: SimulatedOperator | None = None
        self._tool: np.ndarray | None = None
        self._correction: np.ndarray | None = None
        self._correction_time = -np.inf
        self.wrench_publisher = self.create_publisher(WrenchStamped, '/human/wrench',
                                                      STATE_PUBLISHER_QOS)
        self.intended_publisher = self.create_publisher(Vector3Stamped, '~/intended_correction',
                                                        STATE_PUBLISHER_QOS)
        # Written under the state lock only, as everything that publishes is.
        self._push_writer = StampedWriter(WrenchStamped, PUSH_FRAME)
        self._intended_writer = StampedWriter(Vector3Stamped, PUSH_FRAME)
        self.create_subscription(String, TRUTH_TOPIC, self._locked(self._on_truth), LATCHED_QOS)
        self.create_subscription(Path, config.topics.reference, self._locked(self._on_reference),
                                 LATCHED_QOS)
        # The belt's pull the person's hand feels: its tension (z of the sim's belt state).
        self._tension = 0.0
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        if self.sim_time:
            # On sim time the person acts on the stamps of what it hears and never reads the
            # node clock: /clock would cost a third of the operator's CPU for nothing.
            self.forgo_clock_topic()
        self._tick_ns = int(round(1e9 / config.rate_hz))
        self._tick_phase_ns = 0  # the ticks fall on the reference's start stamp
        self._next_tick_ns: int | None = None
        self._tools, self._corrections, self._tensions = (StampedSamples(), StampedSamples(),
                                                          StampedSamples())
        self._listen(config.enabled)
        self._inputs_thread = threading.Thread(target=self._take_inputs, name='operator_inputs',
                                               daemon=True)
        self._inputs_thread.start()
        if not self.sim_time:
            self.create_timer(1.0 / config.rate_hz, self._on_timer)
        self.get_logger().info('waiting for the simulator truth on ' + TRUTH_TOPIC)

    def _take_inputs(self) -> None:
        """The inputs' thread: (un)subscribe as `enabled` says, and take what comes."""
        while not self._stop.is_set():
            self._listen(self.parameters.config.enabled)
            self._inputs.wait(0.1)

    def _listen(self, enabled: bool) -> None:
        """Hear the tool, the correction and the tension while enabled, and nothing of them
        otherwise (in the inputs' thread, or before it starts)."""
        if enabled == self._listening:
            return
        self._inputs.unsubscribe_all()
        with self._state_lock:
            # What was heard before is not this stretch's: the ticks start again on the
            # first tool pose heard (on the same grid), with the samples from then on.
            self._tools.clear(), self._corrections.clear(), self._tensions.clear()
            self._next_tick_ns = None
            self._tool = None
            self._correction, self._correction_time = None, -np.inf
        self._listening = enabled
        if not enabled:
            return
        inputs_qos = LOCKSTEP_QOS if self.sim_time else STATE_SUBSCRIBER_QOS
        # A take hands over the correction and the tension before the tool pose that may
        # end a tick (TICK_LAG_NS covers the other order too). Only a tool pose wakes the
        # thread: a tick is acted at on one, and the three come at the same 500 Hz.
        self._inputs.subscribe(Vector3Stamped, CORRECTION_TOPIC, inputs_qos,
                               self._locked(self._on_correction), wakes=False, raw=True)
        self._inputs.subscribe(Vector3Stamped, BELT_STATE_TOPIC, inputs_qos,
                               self._locked(self._on_belt_state), wakes=False, raw=True)
        self._inputs.subscribe(PoseStamped, TOOL_POSE_TOPIC, inputs_qos,
                               self._locked(self._on_tool), raw=True)

    def _locked(self, callback):
        def locked(message) -> None:
            with self._state_lock:
                callback(message)
        return locked

    def _on_timer(self) -> None:
        with self._state_lock:
            self._update(self.get_clock().now().nanoseconds)

    def destroy_node(self) -> None:
        self._stop.set()
        self._inputs.wake()
        self._inputs_thread.join(timeout=2.0)
        super().destroy_node()

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_truth(self, message: String) -> None:
        try:
            truth = json.loads(message.data)
            offset = np.array(truth['target_offset_m'], dtype=float)
            if offset.shape != (2,) or not np.all(np.isfinite(offset)):
                raise ValueError(f'target_offset_m must be two numbers, got {offset}')
        except (ValueError, KeyError, TypeError) as error:
            self.get_logger().error(f'ignoring unusable truth: {error}')
            return
        base_offset = self.board.base_T_board[:3, :3] @ np.append(offset, 0.0)
        true_board = self.board.with_target_offset(offset)
        if self.intention_kind == 'correcting':
            intention = CorrectingIntention(self._settings, true_board.base_seating_path(),
                                            true_board.base_T_pulley(true_board.looped_on)[:3, 3],
                                            true_board.base_T_board[:3, 2])
        elif self.intention_kind == 'seating':
            intention = SeatingIntention(true_board.base_seating_path())
        else:
            intention = OffsetIntention(self._settings, self.base_p_groove, base_offset)
        self.operator = SimulatedOperator(self._settings, intention,
                                          self.parameters.config.seed)
        # A new truth is a new episode (the sim's reset): the controller's corrections from
        # before it do not say it is following now. (On sim time the sim holds between an
        # episode's end and the next reset, so the last one would look 0 s old.)
        self._corrections.clear()
        self._correction, self._correction_time = None, -np.inf
        self._following_since = None
        self.get_logger().info(f'truth: the target pulley is off by '
                               f'{np.round(offset * 1000, 2).tolist()} mm; correcting for it')

    def _on_reference(self, message: Path) -> None:
        if len(message.poses) < 2:
            self._reference_duration = None
            return
        stamps = [time_to_nanoseconds(pose.header.stamp) for pose in message.poses]
        self._reference_duration = max((stamps[-1] - stamps[0]) * 1e-9, 1e-3)
        phase = max(time_to_nanoseconds(message.header.stamp), 0) % self._tick_ns
        if phase != self._tick_phase_ns and self._next_tick_ns is not None:
            # Onto the new grid from the next tick on (never back over a tick acted at).
            self._next_tick_ns += (phase - self._tick_phase_ns) % self._tick_ns
        self._tick_phase_ns = phase

    def _read(self, raw: bytes, message_type: type,
              topic: str) -> tuple[int, np.ndarray] | None:
        """(stamp in ns, the numbers after the header) of a serialized input; None, said in
        the log, for one that is malformed."""
        try:
            stamp_ns, _, values = read_stamped(raw, message_type)
        except DecodeError as error:
            self.get_logger().warn(f'ignoring {topic}: {error}', throttle_duration_sec=1.0)
            return None
        return stamp_ns, values

    def _on_belt_state(self, raw: bytes) -> None:
        sample = self._read(raw, Vector3Stamped, BELT_STATE_TOPIC)
        if sample is None or not np.isfinite(sample[1][2]):
            return
        stamp, tension = sample[0], sample[1][2]
        if self.sim_time:
            self._tensions.add(stamp, float(tension))
        else:
            self._tension = float(tension)

    def _on_tool(self, raw: bytes) -> None:
        sample = self._read(raw, PoseStamped, TOOL_POSE_TOPIC)
        if sample is None:
            return
        stamp, tool = sample[0], sample[1][:3]
        if not self.sim_time:
            self._tool = tool
            return
        if self._next_tick_ns is not None and stamp < self._next_tick_ns - 10 * self._tick_ns:
            # Time ran back (a restarted simulator): start over.
            self._tools.clear(), self._corrections.clear(), self._tensions.clear()
            self._next_tick_ns = None
        self._tools.add(stamp, tool)
        if self._next_tick_ns is None:
            self._next_tick_ns = ((stamp - self._tick_phase_ns) // self._tick_ns + 1) \
                * self._tick_ns + self._tick_phase_ns
        while self._next_tick_ns + TICK_LAG_NS <= stamp:  # the tick has passed
            self._tick_at(self._next_tick_ns)
            self._next_tick_ns += self._tick_ns

    def _on_correction(self, raw: bytes) -> None:
        sample = self._read(raw, Vector3Stamped, CORRECTION_TOPIC)
        if sample is None:
            return
        stamp, correction = sample
        if self.sim_time:
            self._corrections.add(stamp, correction)
        else:
            self._correction, self._correction_time = correction, self._now()  # s

    def _tick_at(self, tick_ns: int) -> None:
        """Sim time: the person at `tick_ns`, on the samples of that instant."""
        tool, correction = self._tools.newest_at(tick_ns), self._corrections.newest_at(tick_ns)
        tension = self._tensions.newest_at(tick_ns)
        self._tool = tool[1]
        if correction is not None:
            self._correction, self._correction_time = correction[1], correction[0] * 1e-9
        if tension is not None:
            self._tension = tension[1]
        self._update(tick_ns)

    def _update(self, now_ns: int) -> None:
        config = self.parameters.config
        now = now_ns * 1e-9
        following = now - self._correction_time <= config.stale_after
        enabled = config.enabled
        if self.operator is None or self._tool is None or not following or not enabled:
            if self.operator is not None:
                self.operator.reset()  # not guiding: hands off
            self._following_since = None
            if self.sim_time:
                self._publish(now_ns, np.zeros(3), None)  # the lockstep waits for it
            return
        if self._following_since is None:
            self._following_since = now_ns  # the robot has just started along the reference
        # The person's time from there, exact in integer ns: the same numbers in every
        # episode, whatever sim time it started at.
        elapsed = (now_ns - self._following_since) * 1e-9
        progress = elapsed / self._reference_duration if self._reference_duration else 0.0
        reference = self._tool - self._correction
        push, intended = self.operator.force(elapsed, self._tool, reference, progress,
                                             self._tension)
        self._publish(now_ns if self.sim_time else None, push, intended)

    def _publish(self, stamp_ns: int | None, push: np.ndarray,
                 intended: np.ndarray | None) -> None:
        """The push and the intended correction (None: hands off, none), stamped `stamp_ns`
        (None: now)."""
        if stamp_ns is None:
            stamp_ns = self.get_clock().now().nanoseconds
        self.wrench_publisher.publish(
            self._push_writer.write(stamp_ns, np.concatenate([push, np.zeros(3)])))
        if intended is not None:
            self.intended_publisher.publish(self._intended_writer.write(stamp_ns, intended))


def main(args: list[str] | None = None) -> int:
    return run_node(OperatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
