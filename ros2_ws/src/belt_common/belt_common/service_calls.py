"""Calling the graph's services from a node of one's own: a service, a node's parameters.

For the tools that drive the graph from outside (the experiment, the graph tests, the
benchmarks). `spin_until(done, timeout, what)` spins the caller's node until `done()`; the
default spins it alone, and a caller that must also watch something else while it waits (the
experiment checks that no node of its graph has died) passes its own.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

SpinUntil = Callable[[Callable[[], bool], float, str], None]
DEFAULT_TIMEOUT = 20.0  # s


class ServiceCallError(RuntimeError):
    """A service that did not come up, did not answer in time, or failed."""


def spinner(node: Node) -> SpinUntil:
    """spin_until for `node` alone: ServiceCallError naming what it waited for on timeout."""
    def spin_until(done: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise ServiceCallError(f'{what} (after {timeout:.0f} s)')
            rclpy.spin_once(node, timeout_sec=0.01)
    return spin_until


def call_service(node: Node, service_type, name: str, request,
                 timeout: float = DEFAULT_TIMEOUT, spin_until: SpinUntil | None = None,
                 clients: dict | None = None, attempts: int = 1):
    """The response of service `name` to `request`. `clients` keeps the clients of a caller
    that calls the same services again and again (else each call makes and drops one).

    `attempts` > 1 (for a request that may be sent twice): one without an answer within
    `timeout` is sent again. A server that has just started can see a request before its
    answer can reach the client (Fast DDS: "failed to send response (timeout)", the answer
    dropped), and a second request then gets one."""
    spin_until = spin_until or spinner(node)
    client = clients.get(name) if clients is not None else None
    if client is None:
        client = node.create_client(service_type, name)
        if clients is not None:
            clients[name] = client
    try:
        spin_until(client.service_is_ready, timeout, f'service {name} is not available')
        for attempt in range(attempts, 0, -1):
            future = client.call_async(request)
            try:
                spin_until(future.done, timeout, f'service {name} did not answer')
                break
            except ServiceCallError:
                client.remove_pending_request(future)
                if attempt == 1:
                    raise
    finally:
        if clients is None:
            node.destroy_client(client)
    if future.exception() is not None:
        raise ServiceCallError(f'service {name} failed: {future.exception()}')
    return future.result()


def set_parameters(node: Node, target: str, values: Mapping[str, Any], **call
                   ) -> list[SetParametersResult]:
    """Set parameters of node `target` (types from the Python values, as rclpy infers them);
    each one's result, in order."""
    request = SetParameters.Request(parameters=[
        Parameter(name, value=value).to_parameter_msg() for name, value in values.items()])
    return list(call_service(node, SetParameters, f'/{target}/set_parameters', request,
                             **call).results)


def get_parameters(node: Node, target: str, names: list[str], **call) -> dict[str, Any]:
    """The current values of node `target`'s parameters `names`."""
    response = call_service(node, GetParameters, f'/{target}/get_parameters',
                            GetParameters.Request(names=names), **call)
    return {name: parameter_value_to_python(value)
            for name, value in zip(names, response.values)}
