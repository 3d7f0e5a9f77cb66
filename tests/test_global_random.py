"""Background threads' keepalive pings and Hypothesis share the global ``random``.

uvicorn's and websockets' ping payloads are ``random.getrandbits(32)`` in live servers' and
agents' threads; Hypothesis fails a test whose example drawing sees the global state change.
The suite gives those payloads a generator of their own (``tests/conftest.py``).
"""

from __future__ import annotations

import random
import threading
import time

from hypothesis import given, settings
from hypothesis import strategies as st


def test_a_thread_drawing_ping_payloads_leaves_hypothesis_alone() -> None:
    """A thread drawing payloads as fast as it can while Hypothesis draws 10 examples."""
    stop = threading.Event()

    def pinger() -> None:
        while not stop.is_set():
            random.getrandbits(32)
            time.sleep(0)  # let the main thread draw between payloads

    @settings(max_examples=10, derandomize=True, deadline=None, database=None)
    @given(st.lists(st.integers(), min_size=200, max_size=400))
    def draws(values: list[int]) -> None:
        assert len(values) >= 200

    thread = threading.Thread(target=pinger, name="pinger")
    thread.start()
    try:
        draws()
    finally:
        stop.set()
        thread.join()
