"""Real-time requests for a control thread: SCHED_FIFO priority, a CPU of its own, a bound
on the CPUs' wake-up latency (Linux; each says why when the system refuses it)."""

from __future__ import annotations

import os
import struct
import threading


def request_realtime_priority(priority: int) -> str | None:
    """Run the calling thread under SCHED_FIFO at `priority` (Linux); why not, if refused.

    A control loop on a loaded machine otherwise waits for a core behind every runnable
    thread of every process when its sleep ends. 0 keeps normal scheduling.
    """
    if priority <= 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread
    except (AttributeError, OSError) as error:
        return f'no SCHED_FIFO priority {priority} ({error}): normal scheduling'
    return None


def request_cpu(cpu: int) -> str | None:
    """Run the calling thread on `cpu` alone, and the process's other threads (and those
    they start later) on the others it may use; why not, if refused (Linux).

    Nothing else of the process then evicts the thread's caches between its cycles; with
    the CPU isolated from the scheduler (the kernel's `isolcpus=`), nothing at all.
    """
    if cpu < 0:
        return None
    try:
        allowed = os.sched_getaffinity(0)
        others = (allowed - {cpu}) or allowed
        me = threading.get_native_id()
        for task in os.listdir('/proc/self/task'):
            if int(task) != me:
                try:
                    os.sched_setaffinity(int(task), others)
                except ProcessLookupError:
                    pass  # the thread ended meanwhile
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError) as error:
        return f'not pinned to CPU {cpu} ({error})'
    return None


class CpuLatencyRequest:
    """A PM QoS request that every CPU wake within `microseconds`, held while open.

    Written to /dev/cpu_dma_latency as cyclictest does: idle CPUs then skip the states
    that are slow to leave (in a virtual machine, halting the virtual CPU, after which a
    control cycle ran two to three times slower). The kernel drops the request when the
    file closes, with the process at the latest. It costs power: idle CPUs poll.
    """

    PATH = '/dev/cpu_dma_latency'

    def __init__(self, microseconds: int) -> None:
        self._fd: int | None = None
        self.refused: str | None = None
        if microseconds < 0:
            return
        try:
            self._fd = os.open(self.PATH, os.O_WRONLY)
            os.write(self._fd, struct.pack('i', microseconds))
        except OSError as error:
            self.close()
            self.refused = f'no CPU wake-up latency request of {microseconds} us ({error})'

    @property
    def active(self) -> bool:
        return self._fd is not None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
