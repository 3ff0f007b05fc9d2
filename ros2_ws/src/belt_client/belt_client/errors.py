"""The client's errors: CellError and its kinds, saying what failed and where to look."""

from __future__ import annotations

from pathlib import Path


def where_to_look(node: str | None, log: Path | None = None) -> str:
    """' (see the log of node sim: logs/sim.log)', or '' for no node."""
    if node is None:
        return ''
    return f' (see the log of node {node}' + (f': {log})' if log is not None else ')')


class CellError(RuntimeError):
    """Driving the cell failed: the message says what, and which node's log tells why."""

    def __init__(self, message: str, node: str | None = None, log: Path | None = None):
        super().__init__(message + where_to_look(node, log))
        self.node, self.log = node, log


class NodeDied(CellError):
    """A node of the graph is no longer running (its name, its exit, its log)."""


class CellTimeout(CellError):
    """A wait ran out: what was waited for, for how long."""


class ServiceFailed(CellError):
    """A service answered failure, a parameter was refused, or an answer made no sense."""


class PathRefused(ServiceFailed):
    """The planner or the policy server answered an empty path: it has none for that goal."""
