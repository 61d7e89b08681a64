"""Helpers for topic-level tests (importable: pytest.ini puts tests/ on sys.path)."""

import time


def spin_until(executor, predicate, timeout: float) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
    return predicate()


def reference_msg(t_ns: int, ref):
    """A fresh reference message for ``ref`` (an auv_common.reference.Reference) at t_ns."""
    from auv_common import convert

    return convert.fill_reference(convert.new_reference(), t_ns, ref)
