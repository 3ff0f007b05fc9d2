"""Joining a Ray cluster for work fanned out over its nodes (the experiment's cells, the
planner's batches): one place that says what an address means.

`address`: 'local' starts a throw-away cluster of this machine here (with `local_cpus`
CPUs), 'auto' joins the cluster of `ray start` on this machine, anything else is a head's
`host:port`, which must take a TCP connection within 5 s (else ConnectionError). Ray is
imported only here, when asked for: without an address no Ray process is started.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from contextlib import contextmanager

# s to reach a head's port before Ray is asked: ray.init retries an address nobody answers
# at for as long as it is let (seen: still trying after 7 min).
HEAD_CONNECT_TIMEOUT = 5.0


def check_head_reachable(address: str, timeout: float = HEAD_CONNECT_TIMEOUT) -> None:
    """ConnectionError saying so when `address` (host:port) takes no TCP connection."""
    host, separator, port = address.rpartition(':')
    if not separator or not host or not port.isdigit():
        raise ConnectionError(f"Ray address {address!r} is not 'auto', 'local' or host:port")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise ConnectionError(f'no Ray cluster answers at {address} ({error}); start one with '
                              '`ray start --head --port PORT` or give its head\'s address') \
            from None


@contextmanager
def ray_cluster(address: str, local_cpus: int | None = None) -> Iterator[object]:
    """The `ray` module, connected to the cluster at `address` for the block (left as it
    was found: a connection made here is closed here)."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        if address not in ('auto', 'local'):
            check_head_reachable(address)
        ray.init(address=None if address == 'local' else address, include_dashboard=False,
                 log_to_driver=False,
                 **({'num_cpus': local_cpus} if address == 'local' and local_cpus else {}))
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()
