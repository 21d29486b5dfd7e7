"""The e-stop latch (robot_agent.estop): what a stop and a release answer, with or without a run."""

import threading
from types import SimpleNamespace

import msgpack

from hil.protocol.control import EStopRequest, pack
from robot_agent.estop import EStopLatch


def _run(stopped: bool):
    run = SimpleNamespace(run=4, estop=None, stopped=threading.Event())
    if stopped:
        run.stopped.set()
    return run


def test_a_stop_latches_until_released_and_ends_the_run_in_progress():
    run = _run(stopped=True)
    latch = EStopLatch(lambda: run)
    answer = latch.answer(pack(EStopRequest(by="bench")))
    assert answer.ok and answer.stopped and "the run ended" in answer.message and "--release" in answer.message
    assert latch.by == "bench" and run.estop == "bench"
    latch.stop("someone else")
    assert latch.by == "bench"  # the first stop is the one on record
    released = latch.answer(pack(EStopRequest(by="bench", release=True)))
    assert released.ok and released.message == "e-stop released: runs are served again" and latch.by is None
    assert latch.release("bench").message == "was not e-stopped"


def test_a_stop_the_run_does_not_confirm_is_reported_as_such():
    latch = EStopLatch(lambda: _run(stopped=False), wait=0.01)
    answer = latch.stop("op")
    assert not answer.ok and answer.stopped is False and "did not confirm the stop within 0.01 s" in answer.message


def test_a_malformed_or_empty_request_still_stops_the_robot():
    for payload in (b"\xc1garbage", msgpack.packb({"release": "yes"}), None):
        latch = EStopLatch(lambda: None)
        answer = latch.answer(payload)
        assert answer.ok and "no run in progress" in answer.message and latch.by == "hil estop"
