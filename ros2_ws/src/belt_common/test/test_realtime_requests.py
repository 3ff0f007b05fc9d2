"""The real-time requests a control loop makes of Linux: CPU pinning and wake-up latency."""

import os
import struct
import threading

import pytest

from belt_common.realtime import CpuLatencyRequest, request_cpu


def test_no_request_changes_nothing():
    before = os.sched_getaffinity(0)
    assert request_cpu(-1) is None
    assert os.sched_getaffinity(0) == before
    request = CpuLatencyRequest(-1)
    assert not request.active and request.refused is None


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='needs two CPUs')
def test_the_calling_thread_gets_the_cpu_and_the_others_keep_off_it():
    allowed = os.sched_getaffinity(0)
    cpu = max(allowed)
    started = threading.Event()
    finish = threading.Event()
    other = threading.Thread(target=lambda: (started.set(), finish.wait(5.0)))
    other.start()
    started.wait(5.0)
    seen = {}

    def pin():
        seen['refused'] = request_cpu(cpu)
        seen['mine'] = os.sched_getaffinity(0)

    pinning = threading.Thread(target=pin)
    pinning.start()
    pinning.join()
    try:
        assert seen['refused'] is None
        assert seen['mine'] == {cpu}
        assert os.sched_getaffinity(other.native_id) == allowed - {cpu}
        assert os.sched_getaffinity(0) == allowed - {cpu}  # this (main) thread too
    finally:
        finish.set()
        other.join()
        os.sched_setaffinity(0, allowed)


def test_an_impossible_cpu_is_refused_with_the_reason():
    refused = request_cpu(4096 - 1)
    assert refused is not None and 'not pinned to CPU 4095' in refused


def test_a_latency_request_is_held_until_closed_or_refused_with_the_reason():
    request = CpuLatencyRequest(10)
    if not os.access(CpuLatencyRequest.PATH, os.W_OK):
        assert not request.active and 'no CPU wake-up latency request' in request.refused
        return
    try:
        assert request.active and request.refused is None
        # The kernel's PM QoS value while the request is held (readable by anyone).
        with open(CpuLatencyRequest.PATH, 'rb') as device:
            assert struct.unpack('i', device.read(4))[0] <= 10
    finally:
        request.close()
    assert not request.active
