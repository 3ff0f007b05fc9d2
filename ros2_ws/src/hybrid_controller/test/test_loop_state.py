"""The loop's requests and states: the hand-over from the callbacks, the hold semantics and
the text /diagnostics shows."""

import threading

import numpy as np
import pytest

from hybrid_controller.loop_state import LoopState, LoopStateMachine, Request, Requests
from hybrid_controller.reference import ToolReference

PERIOD = 0.002


def two_pose_reference(duration: float = 0.01) -> ToolReference:
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[1, :3, 3] = [0.001, 0.0, 0.0]
    return ToolReference.from_poses(np.array([0.0, duration]), poses)


def message(machine: LoopStateMachine) -> str:
    return machine.state.text(machine.reason)


def test_state_texts_are_the_diagnostics_messages():
    assert [state.text('x') for state in LoopState] == [
        'waiting for /joint_states', 'idle: no reference', 'holding until the reference starts',
        'following', 'at the reference end', 'holding: x']


def test_requests_come_out_in_order_with_the_newest_reference():
    requests = Requests()
    assert requests.take() == ([], None, None) and not requests.pending
    first, second = two_pose_reference(), two_pose_reference(0.02)
    requests.put_reference(first, start=False, start_time=3.0)
    requests.put(Request.HOLD)
    requests.put_reference(second, start=True, start_time=5.5)
    requests.put(Request.RECONFIGURE)
    assert requests.pending  # what the loop peeks at without the lock
    taken, reference, start_time = requests.take()
    assert taken == [Request.HOLD, Request.START, Request.RECONFIGURE]
    assert reference is second and requests.reference is second and start_time == 5.5
    assert not requests.pending and requests.take() == ([], second, 5.5)


def test_a_deferred_request_comes_before_newer_ones():
    requests = Requests()
    requests.put(Request.START)
    deferred, _, _ = requests.take()
    requests.put(Request.STOP)  # a callback, while the loop handled the START
    requests.put_back(deferred)
    assert requests.take()[0] == [Request.START, Request.STOP]


def test_requests_from_several_threads_all_arrive():
    requests, taken = Requests(), []
    kinds = [Request.START, Request.STOP, Request.HOLD, Request.RESUME]
    count = 2000

    def put_all(kind: Request) -> None:
        for _ in range(count):
            requests.put(kind)

    threads = [threading.Thread(target=put_all, args=(kind,)) for kind in kinds]
    for thread in threads:
        thread.start()
    while any(thread.is_alive() for thread in threads) or requests.pending:
        if requests.pending:
            taken += requests.take()[0]
    assert len(taken) == count * len(kinds)
    assert all(taken.count(kind) == count for kind in kinds)


def test_following_advances_the_reference_time_to_the_end():
    machine = LoopStateMachine()
    assert machine.state is LoopState.WAITING and machine.hold_reason() == ''
    machine.idle()
    assert message(machine) == 'idle: no reference'
    reference = two_pose_reference(duration=0.01)
    machine.start(reference)
    assert machine.following is reference and not machine.held
    for cycle in range(5):  # at 0, 2, ..., 8 ms of the 10 ms
        sample = reference.sample(machine.reference_time)
        machine.advance(sample.position, sample.finished, PERIOD)
        assert message(machine) == 'following'
        assert machine.reference_time == pytest.approx((cycle + 1) * PERIOD)
        assert np.array_equal(machine.previous_position, sample.position)
    sample = reference.sample(machine.reference_time)
    machine.advance(sample.position, sample.finished, PERIOD)
    assert sample.finished and message(machine) == 'at the reference end'


def test_an_input_fault_holds_only_while_it_lasts():
    machine = LoopStateMachine()
    machine.start(two_pose_reference())
    machine.input_fault = 'joint state is 12.0 ms old (limit 10 ms)'
    machine.fault(machine.input_fault, latched=False)
    assert message(machine) == 'holding: joint state is 12.0 ms old (limit 10 ms)'
    assert machine.state is LoopState.HOLDING
    assert machine.hold_reason() == 'joint state is 12.0 ms old (limit 10 ms)'
    assert not machine.held and machine.following is not None  # the reference goes on
    machine.input_fault = None  # the next cycle's inputs are good
    machine.advance(np.zeros(3), False, PERIOD)
    assert message(machine) == 'following' and machine.hold_reason() == ''


@pytest.mark.parametrize('release', ['resume', 'start'])
def test_a_latched_fault_holds_until_resume_or_start(release):
    machine = LoopStateMachine()
    reference = two_pose_reference()
    machine.start(reference)
    machine.fault('force z 90.0 N beyond the limit 80.0 N', latched=True)
    for _ in range(3):  # cycles later, with good inputs
        assert machine.held
        machine.stand_still()
        assert message(machine) == 'holding: force z 90.0 N beyond the limit 80.0 N'
    machine.input_fault = 'no wrench received'
    assert machine.hold_reason() == 'force z 90.0 N beyond the limit 80.0 N'  # the latched
    machine.input_fault = None
    machine.stop()  # a stop keeps the fault: the idle loop says it holds, and why
    machine.idle()
    assert message(machine) == 'holding: force z 90.0 N beyond the limit 80.0 N'
    if release == 'resume':
        machine.resume()
        machine.idle()
        assert message(machine) == 'idle: no reference'
    else:
        machine.start(reference)
        assert machine.reference_time == 0.0 and machine.previous_position is None
    assert not machine.held and machine.hold_reason() == ''


def test_the_users_hold_freezes_the_reference_until_resumed():
    machine = LoopStateMachine()
    machine.start(two_pose_reference())
    machine.advance(np.zeros(3), False, PERIOD)
    machine.hold()
    assert machine.held and machine.hold_reason() == 'on request'
    machine.stand_still()
    assert message(machine) == 'holding: on request'
    assert machine.reference_time == pytest.approx(PERIOD)  # stand_still does not advance
    machine.fault('reference jumps 20.0 mm (limit 10 mm)', latched=True)
    machine.stand_still()  # a latched fault's reason comes before the user's
    assert message(machine) == 'holding: reference jumps 20.0 mm (limit 10 mm)'
    machine.resume()
    assert not machine.held and machine.hold_reason() == ''


def test_a_dropped_reference_holds_with_its_reason():
    machine = LoopStateMachine()
    machine.start(two_pose_reference())
    machine.drop("control cycle failed: ValueError('x')")
    assert machine.following is None and machine.held
    assert message(machine) == "holding: control cycle failed: ValueError('x')"
    machine.idle()
    assert message(machine) == "holding: control cycle failed: ValueError('x')"
    assert machine.hold_reason() == "control cycle failed: ValueError('x')"


def test_a_reference_stamped_ahead_holds_until_its_start_time():
    machine = LoopStateMachine()
    machine.start(two_pose_reference(), start_time=10.0)
    assert machine.before_start(9.998) and machine.state is LoopState.STARTING
    assert not machine.before_start(10.0)  # due: the loop follows from this cycle on
    assert machine.starting_now() and not machine.starting_now()  # begun once
    machine.start(two_pose_reference())      # no start time: at once
    assert not machine.before_start(0.0) and not machine.starting_now()
