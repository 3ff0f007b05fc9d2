"""Run node executables of the install tree as separate processes, as `ros2 run` would.

`ros2cli` and `launch_ros` are not available as wheels, so the end-to-end runner and the
graph tests start nodes with this instead: the executable is found exactly where
`ros2 run <package> <executable>` looks (`<prefix>/lib/<package>/<executable>` through the
ament index), and stopping sends SIGINT first, as a launch system does.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import get_package_prefix


def executable_path(package: str, executable: str) -> Path:
    path = Path(get_package_prefix(package), 'lib', package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'no executable {executable!r} in package {package!r} '
                                f'(looked for {path})')
    return path


@dataclass(frozen=True)
class NodeSpec:
    """One process of a graph: what a launch file's `Node(package=, executable=,
    parameters=[file, ..., {name: value}])` says, files first, then the values."""
    package: str
    executable: str
    parameter_files: tuple[Path, ...] = ()
    parameters: dict[str, object] = field(default_factory=dict)


def ros_arguments(parameter_files: tuple[Path, ...] | list[Path],
                  parameters: dict[str, object]) -> list[str]:
    """`--ros-args --params-file F ... -p name:=value ...`: the files in order, then the
    values (later ones win, as in a launch file)."""
    if not parameter_files and not parameters:
        return []
    arguments = ['--ros-args']
    for path in parameter_files:
        arguments += ['--params-file', str(path)]
    for name, value in parameters.items():
        arguments += ['-p', f'{name}:={parameter_text(value)}']
    return arguments


def parameter_text(value: object) -> str:
    """A parameter value as `-p name:=value` writes it (YAML, as rcl parses it)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(parameter_text(item) for item in value) + ']'
    return str(value)


@dataclass
class NodeProcess:
    package: str
    executable: str
    parameters: dict[str, object] = field(default_factory=dict)
    log_path: Path | None = None
    parameter_files: tuple[Path, ...] = ()
    process: subprocess.Popen | None = None
    environment: dict[str, str] = field(default_factory=dict)  # added to this process's

    def start(self) -> NodeProcess:
        command = [str(executable_path(self.package, self.executable)),
                   *ros_arguments(self.parameter_files, self.parameters)]
        # Appended: a rerun of the same graph (a resumed experiment) keeps the earlier logs.
        output = open(self.log_path, 'a') if self.log_path else subprocess.DEVNULL
        self.process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT,
                                        env={**os.environ, **self.environment},
                                        start_new_session=True)
        return self

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT, then SIGKILL after `timeout`; returns the exit code (negative: signal)."""
        self.interrupt()
        return self.finish(timeout)

    def interrupt(self) -> None:
        """SIGINT, if it is running: it shuts down as on Ctrl-C."""
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)

    def finish(self, timeout: float) -> int:
        """Wait at most `timeout` s for it to end, then SIGKILL; the exit code (negative:
        signal)."""
        if self.process is None:
            return 0
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        return self.process.returncode


class NodeExited(RuntimeError):
    """A node of the graph is no longer running; names it, its exit code and its log."""


class Graph:
    """A graph's node processes, by executable name: start, watch, restart, stop."""

    def __init__(self, specs: list[NodeSpec], log_dir: Path) -> None:
        self.specs = {spec.executable: spec for spec in specs}
        self.log_dir = log_dir
        self.processes: dict[str, NodeProcess] = {}

    def start(self, name: str, **parameters: object) -> None:
        """Start node `name` as specified, `parameters` overriding its parameters."""
        spec = self.specs[name]
        self.log_dir.mkdir(parents=True, exist_ok=True)
        process = NodeProcess(spec.package, spec.executable, {**spec.parameters, **parameters},
                              self.log_dir / f'{name}.log', spec.parameter_files)
        self.processes[name] = process.start()

    def stop(self, name: str) -> int:
        process = self.processes.pop(name, None)
        return process.stop() if process is not None else 0

    def restart(self, name: str, **parameters: object) -> None:
        self.stop(name)
        self.start(name, **parameters)

    def check(self) -> None:
        """Raise NodeExited if a started node is no longer running."""
        for name, process in self.processes.items():
            if not process.running():
                code = process.process.returncode
                how = (f'was killed by signal {-code}' if code < 0 else f'exited with code {code}')
                raise NodeExited(f'node {name} {how} (log: {process.log_path})')

    def pids(self) -> dict[str, int]:
        return {name: process.process.pid for name, process in self.processes.items()}

    def stop_all(self, timeout: float = 5.0) -> dict[str, int]:
        """SIGINT to every node at once, in reverse start order, and SIGKILL to those still
        running `timeout` s later; their exit codes. (They shut down side by side: one
        after another, a cell's five took 1.5-2 s.)"""
        stopping = list(reversed(self.processes.items()))
        for _, process in stopping:
            process.interrupt()
        deadline = time.monotonic() + timeout
        codes = {}
        try:
            for name, process in stopping:
                codes[name] = process.finish(max(deadline - time.monotonic(), 0.0))
                del self.processes[name]
        finally:
            # Interrupted while waiting (a second Ctrl-C): no node is left running unseen.
            for process in self.processes.values():
                process.finish(0.0)
        return codes
