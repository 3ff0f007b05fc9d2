"""The Jazzy main-loop idiom every node of the project runs in, with a SIGINT that shuts the
context down instead of raising KeyboardInterrupt on a random line."""

from __future__ import annotations

import _thread
import signal
import sys
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy import ok as context_ok
from rclpy.exceptions import InvalidParameterValueException, NotInitializedException
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node

from belt_common.rclpy_internals import RCLError
from belt_description.config import ConfigError

# How long, after a SIGINT, rclpy's signal thread gets to shut the context down.
SIGINT_SHUTDOWN_WAIT = 1.0  # s


class _SigintWatcher:
    """Wakes the executor once a SIGINT has shut the context down.

    rclpy's handler, which chains to ours, leaves it to a thread of its own to trigger the
    executors' SIGINT guard conditions and to shut the context down. An executor that the
    guard woke before the context was down goes back to waiting, and with nothing else due
    (a node on /clock after the simulator stopped) it never wakes again. So a thread waits
    for the context to go down and then wakes the executor, which sees that and leaves
    spin. Not the handler itself: it runs between two bytecodes of the main thread, which
    may hold the context's lock (rclpy.ok) at that moment, and it must take no lock the
    main thread can hold.
    """

    def __init__(self) -> None:
        self.signalled = threading.Event()  # set only by the handler, waited on only here
        self.executor: Executor | None = None  # the one run_node spins
        threading.Thread(target=self._watch, name='sigint_watcher', daemon=True).start()

    def on_sigint(self, signum: int, frame: object) -> None:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # a second one interrupts
        self.signalled.set()

    def _watch(self) -> None:
        self.signalled.wait()
        deadline = time.monotonic() + SIGINT_SHUTDOWN_WAIT
        while context_ok() and time.monotonic() < deadline:
            time.sleep(0.001)
        if context_ok():
            _thread.interrupt_main()  # rclpy did not shut down: stop as Python would
        elif self.executor is not None:
            self.executor.wake()


_sigint_watcher: _SigintWatcher | None = None


def init_rclpy(args: list[str] | None = None) -> None:
    """rclpy.init, with a SIGINT shutting the context down instead of raising on any line.

    rclpy's handler chains to the one it replaced, and Python's default raises
    KeyboardInterrupt on whatever line the main thread is at. Inside the executor's
    ThreadPoolExecutor.submit, between a new worker's start and its registration, that
    leaves a worker the interpreter's exit waits for forever (a policy_server hung so in 3
    of 85 stops). Our handler goes in before rclpy.init, so that rclpy chains to it; once
    per process (a second signal.signal would replace rclpy's handler, which rclpy does
    not install again).
    """
    global _sigint_watcher
    if _sigint_watcher is None:
        _sigint_watcher = _SigintWatcher()
        signal.signal(signal.SIGINT, _sigint_watcher.on_sigint)
    rclpy.init(args=args)
    if _sigint_watcher.signalled.is_set():
        rclpy.try_shutdown()  # the SIGINT came before rclpy's handler was in place


def run_node(make_node: Callable[[], Node], args: list[str] | None = None,
             threads: int = 1) -> int:
    """Create the node, spin it until SIGINT or shutdown, and clean up (Jazzy idiom).

    `threads` > 1 spins a MultiThreadedExecutor, for nodes whose long service calls must
    not stall their other callbacks (those sit in separate callback groups).
    A configuration or parameter error is reported on stderr as one line and gives exit
    code 2 instead of a traceback.
    """
    init_rclpy(args)
    node = None
    try:
        node = make_node()
        executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                    else SingleThreadedExecutor())
        executor.add_node(node)
        _sigint_watcher.executor = executor
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, ValueError, InvalidParameterValueException) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except (RCLError, RuntimeError, NotInitializedException):
        # SIGINT shuts the context down from rclpy's signal handler; if that lands while the
        # executor builds its wait set or takes a message, rclpy raises RCLError (or a
        # pybind11 RuntimeError from the take) instead of ExternalShutdownException, and a
        # node still being built gets NotInitializedException. That is a clean shutdown
        # too; with the context still up it is a real error.
        if context_ok():
            raise
    finally:
        _sigint_watcher.executor = None
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
