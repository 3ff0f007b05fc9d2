"""SIGINT stops a node by shutting its context down, never by an exception on a random line.

Each case runs in its own interpreter: signal handlers and rclpy's context are per process.
"""

import signal
import subprocess
import sys
import textwrap
import time

TIMEOUT = 30.0  # s, for an interpreter that imports rclpy


def run(script: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', textwrap.dedent(script)], capture_output=True,
                          text=True, timeout=TIMEOUT)


def stop_once(script: str) -> tuple[int, float]:
    """Run a node script until it prints 'spinning', SIGINT it: (exit code, s to exit)."""
    process = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, text=True)
    assert process.stdout.readline() == 'spinning\n'
    time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    started = time.monotonic()
    try:
        return process.wait(5.0), time.monotonic() - started
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait(), float('inf')


def test_a_first_sigint_shuts_the_context_down_and_a_second_one_interrupts():
    result = run('''
        import os, signal, time
        import rclpy
        from belt_common.node_main import init_rclpy
        init_rclpy()
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)  # Python runs its handler between two bytecodes of the main thread
        print('ok after the first:', rclpy.ok())
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5.0)
        except KeyboardInterrupt:
            print('the second raised KeyboardInterrupt')
    ''')
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ['ok after the first: False',
                                          'the second raised KeyboardInterrupt']


def test_a_node_on_a_thread_pool_exits_cleanly_when_sigint_lands_mid_callback():
    # The executor hands each timer callback to its ThreadPoolExecutor; a KeyboardInterrupt
    # inside that hand-over used to leave a worker the interpreter's exit waited for.
    result = run('''
        import os, signal
        from rclpy.node import Node
        from belt_common.node_main import run_node

        class Busy(Node):
            def __init__(self):
                super().__init__('sigint_probe')
                self.calls = 0
                self.create_timer(0.002, self.tick)

            def tick(self):
                self.calls += 1
                if self.calls == 50:
                    os.kill(os.getpid(), signal.SIGINT)

        raise SystemExit(run_node(Busy, threads=2))
    ''')
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr


def test_a_node_with_nothing_due_leaves_spin_on_sigint_every_time():
    # On sim time with no /clock nothing but the SIGINT wakes the executor; woken before
    # the context was down, it used to go back to waiting for good.
    script = textwrap.dedent('''
        import sys
        from rclpy.node import Node
        from belt_common.node_main import run_node

        class Idle(Node):
            def __init__(self):
                super().__init__('sigint_idle_probe')
                self.create_timer(1.0, lambda: None)  # on a sim clock that never runs
                print('spinning', flush=True)

        raise SystemExit(run_node(Idle, ['--ros-args', '-p', 'use_sim_time:=true']))
    ''')
    exits = [stop_once(script) for _ in range(10)]
    assert [code for code, _ in exits] == [0] * 10, exits
    assert max(seconds for _, seconds in exits) < 2.0, exits


def test_sigint_while_the_main_thread_holds_the_contexts_lock_still_stops_the_node():
    # Python runs the handler between two bytecodes of the main thread, which can be inside
    # rclpy.ok() holding the context's lock: a handler that asked rclpy.ok() itself waited
    # for that lock forever (7 of 10 stops of this node).
    script = textwrap.dedent('''
        import rclpy
        from rclpy.node import Node
        from belt_common.node_main import run_node

        class Polling(Node):
            def __init__(self):
                super().__init__('sigint_polling_probe')
                self.create_timer(0.002, self.poll)
                print('spinning', flush=True)

            def poll(self):
                for _ in range(500):
                    rclpy.ok()

        raise SystemExit(run_node(Polling))
    ''')
    exits = [stop_once(script) for _ in range(10)]
    assert [code for code, _ in exits] == [0] * 10, exits
    assert max(seconds for _, seconds in exits) < 2.0, exits
