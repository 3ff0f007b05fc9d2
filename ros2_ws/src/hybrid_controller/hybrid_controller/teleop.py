"""Node `teleop`: push the (simulated) arm from the keyboard.

    ros2_ws/install/hybrid_controller/lib/hybrid_controller/teleop [--ros-args -p force:=10.0]

Keys (in the terminal that runs it): w/s push along +x/-x of the robot base, a/d along
+y/-y, r/f along +z/-z, space lets go, +/- change the force, q quits. A key pushes for
`hold` seconds, so holding it down (key repeat) keeps pushing and releasing it lets go. The
push goes to `/human/wrench` (WrenchStamped, base frame) at 50 Hz, which the simulator
applies to the tool, as a person's hand would; the compliant controller yields to it.
"""

from __future__ import annotations

import select
import sys
import termios
import threading
import time
import tty

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter

from belt_common.answering_node import AnsweringNode
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.qos import STATE_PUBLISHER_QOS

KEYS = {'w': (0, 1.0), 's': (0, -1.0), 'a': (1, 1.0), 'd': (1, -1.0), 'r': (2, 1.0),
        'f': (2, -1.0)}
class TeleopNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__('teleop')
        self.parameters = NodeParameters(self, 'hybrid_controller', 'teleop')
        self.max_force = self.parameters.schema.parameters['force'].bounds[1]  # N
        if not sys.stdin.isatty():
            raise ValueError('teleop reads keys from a terminal; stdin is not one')
        self.publisher = self.create_publisher(WrenchStamped, '/human/wrench',
                                               STATE_PUBLISHER_QOS)
        self._push = np.zeros(3)
        self._until = 0.0
        self._lock = threading.Lock()
        self._terminal = termios.tcgetattr(sys.stdin)
        threading.Thread(target=self._read_keys, daemon=True).start()
        self.create_timer(0.02, self._publish)
        print(__doc__.split('\n\n')[2], flush=True)

    def _read_keys(self) -> None:
        tty.setcbreak(sys.stdin.fileno())
        try:
            while True:
                ready, _, _ = select.select([sys.stdin], [], [], 0.1)
                if not ready:
                    continue
                key = sys.stdin.read(1)
                config = self.parameters.config
                force = config.force
                with self._lock:
                    if key in KEYS:
                        axis, sign = KEYS[key]
                        self._push = np.zeros(3)
                        self._push[axis] = sign * force
                        self._until = time.monotonic() + config.hold
                    elif key == ' ':
                        self._push, self._until = np.zeros(3), 0.0
                    elif key in '+-':
                        step = 2.0 if key == '+' else -2.0
                        value = float(np.clip(force + step, 0.0, self.max_force))
                        self.set_parameters([Parameter('force', Parameter.Type.DOUBLE, value)])
                        print(f'force {value:.0f} N', flush=True)
                    elif key == 'q':
                        raise KeyboardInterrupt
        except KeyboardInterrupt:
            self._push = np.zeros(3)
            self.context.try_shutdown()
        finally:
            termios.tcsetattr(sys.stdin, termios.TCSADRAIN, self._terminal)

    def _publish(self) -> None:
        with self._lock:
            push = self._push if time.monotonic() < self._until else np.zeros(3)
        message = WrenchStamped()
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = 'base_link'
        message.wrench.force.x, message.wrench.force.y, message.wrench.force.z = map(float, push)
        self.publisher.publish(message)

    def destroy_node(self) -> None:
        termios.tcsetattr(sys.stdin, termios.TCSADRAIN, self._terminal)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(TeleopNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
