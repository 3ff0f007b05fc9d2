"""An address no Ray cluster answers at is a clear error at once, not a wait without end."""

import socket
import time

import pytest

from belt_common.ray_cluster import check_head_reachable, ray_cluster


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def test_an_address_nobody_answers_at_is_refused_within_the_connect_timeout():
    address = f'127.0.0.1:{free_port()}'
    started = time.monotonic()
    with pytest.raises(ConnectionError, match=f'no Ray cluster answers at {address}'):
        with ray_cluster(address):
            pass
    assert time.monotonic() - started < 6.0
    import ray
    assert not ray.is_initialized()


@pytest.mark.parametrize('address', ['10.0.0.5', ':6379', 'head:port', ''])
def test_a_malformed_address_is_refused(address):
    with pytest.raises(ConnectionError, match='is not .auto., .local. or host:port'):
        check_head_reachable(address)


def test_a_listening_port_is_reachable():
    with socket.socket() as server:
        server.bind(('127.0.0.1', 0))
        server.listen()
        check_head_reachable(f'127.0.0.1:{server.getsockname()[1]}', timeout=1.0)
