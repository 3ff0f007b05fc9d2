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
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import get_package_prefix


def executable_path(package: str, executable: str) -> Path:
    path = Path(get_package_prefix(package), 'lib', package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'no executable {executable!r} in package {package!r} '
                                f'(looked for {path})')
    return path


@dataclass
class NodeProcess:
    package: str
    executable: str
    parameters: dict[str, object] = field(default_factory=dict)
    log_path: Path | None = None
    process: subprocess.Popen | None = None

    def start(self) -> 'NodeProcess':
        command = [str(executable_path(self.package, self.executable))]
        if self.parameters:
            command.append('--ros-args')
            for name, value in self.parameters.items():
                text = str(value).lower() if isinstance(value, bool) else str(value)
                command += ['-p', f'{name}:={text}']
        # Appended: a rerun of the same graph (a resumed experiment) keeps the earlier logs.
        output = open(self.log_path, 'a') if self.log_path else subprocess.DEVNULL
        self.process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT,
                                        start_new_session=True)
        return self

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT, then SIGKILL after `timeout`; returns the exit code (negative: signal)."""
        if self.process is None:
            return 0
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        return self.process.returncode
