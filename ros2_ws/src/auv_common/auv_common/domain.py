"""ROS domain ids handed out without collision between processes on one host.

Two graphs in the same domain hear each other. Missions, campaign runs and test sessions each
take a domain of their own with :func:`allocate`: an exclusive ``flock`` on
``<lock dir>/<id>.lock``, held as long as the returned :class:`Domain` is open (the kernel
drops it when the process dies, even by SIGKILL, so a crash never leaks a domain). Ids come
from 1-101 and 215-232, the ranges where Fast DDS's port arithmetic stays valid (ROS2-NOTES).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

VALID_IDS = (*range(1, 102), *range(215, 233))
LOCK_DIR = Path(tempfile.gettempdir()) / 'auv-ros-domains'


class NoDomainError(RuntimeError):
    """Every domain id is taken on this host."""


def is_valid(domain_id: int) -> bool:
    """Whether ``domain_id`` is one of :data:`VALID_IDS` or 0 (the ROS default domain)."""
    return domain_id in VALID_IDS or domain_id == 0


@dataclass
class Domain:
    """A domain id held by this process until :meth:`release` (or the process ends)."""

    id: int
    _fd: int | None = None

    def release(self) -> None:
        """Close the lock file so another process may take the id; idempotent."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> Domain:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def allocate(*, lock_dir: Path = LOCK_DIR, start: int | None = None) -> Domain:
    """The first free id, searching from ``start`` (default: spread by pid, so concurrent
    allocations rarely contend for the same file)."""
    lock_dir.mkdir(parents=True, exist_ok=True)
    n = len(VALID_IDS)
    first = (os.getpid() if start is None else start) % n
    for i in range(n):
        domain_id = VALID_IDS[(first + i) % n]
        fd = os.open(lock_dir / f'{domain_id}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return Domain(domain_id, fd)
    raise NoDomainError(f'all {n} ROS domain ids are in use on this host ({lock_dir})')
