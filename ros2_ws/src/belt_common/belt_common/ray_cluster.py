"""Joining a Ray cluster for work fanned out over its nodes (the experiment's cells, the
planner's batches): one place that says what an address means.

`address`: 'local' starts a throw-away cluster of this machine here (with `local_cpus`
CPUs), 'auto' joins the cluster of `ray start` on this machine, anything else is a head's
`host:port`. Ray is imported only here, when asked for: without an address no Ray process
is started.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


@contextmanager
def ray_cluster(address: str, local_cpus: int | None = None) -> Iterator[object]:
    """The `ray` module, connected to the cluster at `address` for the block (left as it
    was found: a connection made here is closed here)."""
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=None if address == 'local' else address, include_dashboard=False,
                 log_to_driver=False,
                 **({'num_cpus': local_cpus} if address == 'local' and local_cpus else {}))
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()
