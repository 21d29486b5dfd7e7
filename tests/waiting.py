"""Waiting on a condition instead of sleeping: the tests' one synchronisation helper."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")
POLL = 0.005  # [s] between two looks at the condition


def until(condition: Callable[[], T], timeout: float = 10.0, what: str = "the condition") -> T:
    """The first truthy value of ``condition()``; AssertionError naming ``what`` after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within {timeout:g} s")
        time.sleep(POLL)
    return value


def connected(*sessions, timeout: float = 10.0) -> None:
    """Until every Zenoh session has a peer or a router."""
    for s in sessions:
        until(lambda s=s: list(s.info.peers_zid()) or list(s.info.routers_zid()), timeout, "a Zenoh connection")


def matched(publisher, timeout: float = 10.0) -> None:
    """Until a Zenoh publisher has a matching subscriber."""
    until(lambda: publisher.matching_status.matching, timeout, f"a subscriber of {publisher.key_expr}")
