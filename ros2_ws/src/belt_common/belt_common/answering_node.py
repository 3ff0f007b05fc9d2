"""A Node whose services keep trying to send an answer the middleware could not deliver yet.

A server can take a request before it has matched the client's answer reader: discovery
sends a participant's writers and readers on separate streams, so under load the client's
request writer can be known to the server well before its reader. Fast DDS then waits
100 ms for the match, gives up and drops the answer ("failed to send response (timeout):
client will not receive response", a RuntimeWarning from rclpy), and the client waits for
ever; the first call to a freshly started node is the one most at risk. Every node of the
project derives from `AnsweringNode`; its services, rclpy's parameter services included,
send again until the answer goes out or `ANSWER_PATIENCE` has passed, so one answer costs
one computation. It is a `LeanNode` too: its endpoints come without rclpy's default
QoS-event handlers.
"""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Callable

from rclpy.service import Service

from belt_common.lean_node import LeanNode

# How long a server keeps trying to deliver one answer; each try waits 100 ms for the match.
ANSWER_PATIENCE = 5.0  # s
UNDELIVERED = 'failed to send response'
# catch_warnings swaps process-wide state: sends of a multi-threaded node take turns.
_SENDING = threading.Lock()


def send_until_delivered(send: Callable[[], None], patience: float = ANSWER_PATIENCE) -> int:
    """Call `send` until the middleware does not report the answer undelivered: the number of
    calls it took, or 0 if `patience` (s) ran out first."""
    deadline = time.monotonic() + patience
    tries = 0
    while True:
        tries += 1
        # rclpy reports the drop as a warning, not an error: record what the send warns.
        with _SENDING, warnings.catch_warnings(record=True) as reported:
            warnings.simplefilter('always')
            send()
        undelivered = False
        for warning in reported:
            if str(warning.message).startswith(UNDELIVERED):
                undelivered = True
            else:  # not ours to judge: passed on as it came
                warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                       warning.lineno)
        if not undelivered:
            return tries
        if time.monotonic() >= deadline:
            return 0


class AnsweringNode(LeanNode):
    """A LeanNode, with services that send their answers until they are delivered."""

    answer_patience = ANSWER_PATIENCE  # s

    def create_service(self, srv_type, srv_name: str, callback, **kwargs) -> Service:
        service = super().create_service(srv_type, srv_name, callback, **kwargs)
        send_once = service.send_response

        def send_response(response, header) -> None:
            tries = send_until_delivered(lambda: send_once(response, header),
                                         self.answer_patience)
            if tries == 0:
                self.get_logger().warn(
                    f'{service.srv_name}: answer not delivered within {self.answer_patience:g} s '
                    '(the client\'s reader never matched): dropped')
            elif tries > 1:
                self.get_logger().info(
                    f'{service.srv_name}: answer delivered on try {tries} (the client\'s '
                    'reader matched late)')

        # The executor answers through the instance's send_response (rclpy executors.py).
        service.send_response = send_response
        return service
