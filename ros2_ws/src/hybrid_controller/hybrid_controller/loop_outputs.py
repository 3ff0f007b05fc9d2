"""What the control loop sends: the joint command in the cycle, the rest from a thread.

The messages are written as CDR bytes (`belt_common.serialized`), cheaper than rclpy's
message objects. The tool pose and correction go out from a thread of their own (the idea
of ros2_control's realtime publisher), so a publication's cost never lands in the cycle:
the loop only queues what it measured.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped, Vector3Stamped

from belt_common.messages import matrix_to_pose_values
from belt_common.realtime import request_realtime_priority
from belt_common.serialized import CommandWriter, StampedWriter

STATE_QUEUE = 1000  # tool poses and corrections waiting for their thread (1 s at 500 Hz)


class LoopOutputs:
    """The command publisher, and the tool pose and correction publishers behind a queue."""

    def __init__(self, command_publisher, tool_pose_publisher, correction_publisher,
                 dof: int, base_frame: str, context, logger) -> None:
        self._command_publisher = command_publisher
        self._command_writer = CommandWriter(dof)
        self._tool_pose_publisher = tool_pose_publisher
        self._correction_publisher = correction_publisher
        self._tool_pose_writer = StampedWriter(PoseStamped, base_frame)
        self._correction_writer = StampedWriter(Vector3Stamped, base_frame)
        self._context, self._logger = context, logger
        self._queue: deque[tuple[str, int, np.ndarray]] = deque(maxlen=STATE_QUEUE)
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def send(self, q: np.ndarray) -> None:
        """Publish the joint position command, now."""
        self._command_publisher.publish(self._command_writer.write(q))

    def queue_tool_pose(self, stamp_ns: int, base_T_tool: np.ndarray) -> None:
        self._queue.append(('tool_pose', stamp_ns, base_T_tool))

    def queue_correction(self, stamp_ns: int, correction: np.ndarray) -> None:
        self._queue.append(('correction', stamp_ns, correction))

    def wake(self) -> None:
        """Let the publisher thread publish what was queued (once per cycle)."""
        if self._queue:
            self._ready.set()

    def start(self, realtime_priority: int) -> None:
        """Start the publisher thread, under SCHED_FIFO at `realtime_priority` (0: none)."""
        self._thread = threading.Thread(target=self._publish, args=(realtime_priority,),
                                        name='state_publisher', daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._ready.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def _publish(self, realtime_priority: int) -> None:
        """The publisher thread: the queued tool poses and corrections, in order."""
        request_realtime_priority(realtime_priority)
        while not self._stop.is_set():
            self._ready.wait(0.1)
            self._ready.clear()
            while self._queue and self._context.ok():
                kind, stamp_ns, value = self._queue.popleft()
                try:
                    if kind == 'tool_pose':
                        self._tool_pose_publisher.publish(self._tool_pose_writer.write(
                            stamp_ns, matrix_to_pose_values(value)))
                    else:
                        self._correction_publisher.publish(
                            self._correction_writer.write(stamp_ns, value))
                except Exception as error:  # noqa: BLE001 - shutting down, or a real fault
                    if self._context.ok():
                        self._logger.error(f'publishing {kind} failed: {error!r}')
