"""An answer Fast DDS cannot deliver yet is sent again, within the node's patience, and a
node that gives up on one answer goes on serving the next."""

import os
import time
import warnings

import pytest
import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from belt_common.answering_node import AnsweringNode, send_until_delivered

SERVICE = f'/answering_test_{os.getpid()}'
PATIENCE = 0.3  # s


class ImpatientServer(AnsweringNode):
    answer_patience = PATIENCE

    def __init__(self, context: Context) -> None:
        super().__init__('answering_test_server', context=context)
        self.requests = 0
        self.create_service(Trigger, SERVICE, self._on_request)

    def _on_request(self, request, response):
        self.requests += 1
        response.success, response.message = True, f'answer {self.requests}'
        return response


@pytest.fixture
def graph():
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    server = ImpatientServer(context)
    caller = rclpy.create_node('answering_test_caller', context=context)
    executor.add_node(server)
    executor.add_node(caller)
    yield executor, server, caller
    executor.shutdown()
    server.destroy_node()
    caller.destroy_node()
    rclpy.shutdown(context=context)


def spin_until(executor, done, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, 'timed out'
        executor.spin_once(timeout_sec=0.01)


def test_a_send_the_middleware_reports_undelivered_is_retried_until_it_goes_out():
    reports = iter(['failed to send response (timeout): client will not receive response'] * 2)

    def send() -> None:
        report = next(reports, None)
        if report is not None:
            warnings.warn(report, RuntimeWarning, stacklevel=2)

    assert send_until_delivered(send, patience=5.0) == 3


def test_a_server_gives_up_on_an_undeliverable_answer_and_answers_the_next_client(graph):
    executor, server, caller = graph
    # A client whose answer reader asks for a deadline the server's writer does not offer:
    # its requests reach the server, the server's answers can never reach it.
    unreachable = caller.create_client(
        Trigger, SERVICE, qos_profile=QoSProfile(depth=10, deadline=Duration(seconds=1)))
    longest_spin = 0.0  # s: the spin that takes a request also sends (and resends) its answer
    deadline = time.monotonic() + 10.0
    while server.requests == 0:
        assert time.monotonic() < deadline, 'the request never reached the server'
        unreachable.call_async(Trigger.Request())
        spun = time.monotonic()
        executor.spin_once(timeout_sec=0.1)
        longest_spin = max(longest_spin, time.monotonic() - spun)
    assert PATIENCE <= longest_spin < PATIENCE + 1.0

    reachable = caller.create_client(Trigger, SERVICE)
    spin_until(executor, reachable.service_is_ready)
    future = reachable.call_async(Trigger.Request())
    spin_until(executor, future.done)
    assert future.result().message == f'answer {server.requests}'
