"""ROS domain ids handed out without collision between processes on one host.

Two graphs in the same domain hear each other. Missions, campaign runs and test sessions each
take a domain of their own with :func:`allocate`: an exclusive ``flock`` on
``<lock dir>/<id>.lock``, held as long as the returned :class:`Domain` is open (the kernel
drops it when the process dies, even by SIGKILL, so a crash never leaks a domain). Ids come
from 1-101 and 215-232, the ranges where Fast DDS's port arithmetic stays valid (ROS2-NOTES).

A domain asked for by name (``ROS_DOMAIN_ID``, as every ROS 2 tool honours it) is taken with
:func:`claim`: its lock when free; when another process holds it, that process must be the
parent that handed the domain down (a test session that leased it, exported ``ROS_DOMAIN_ID``
and started the tool), else :class:`DomainInUseError`: two runs told the same domain by an
inherited environment (concurrent campaign runs under that session, say) would hear each
other. The holder is read from the kernel's table of locks (``/proc/locks``). :func:`hold`
takes an id without refusing (``auv-mission --domain``: the caller decided).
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


class DomainInUseError(RuntimeError):
    """The domain asked for is held by another run of ours (not an ancestor of this one)."""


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
    n = len(VALID_IDS)
    first = (os.getpid() if start is None else start) % n
    for i in range(n):
        lease = _try_lock(VALID_IDS[(first + i) % n], lock_dir)
        if lease is not None:
            return lease
    raise NoDomainError(f'all {n} ROS domain ids are in use on this host ({lock_dir})')


def _lock_file(domain_id: int, lock_dir: Path) -> int:
    lock_dir.mkdir(parents=True, exist_ok=True)
    return os.open(lock_dir / f'{domain_id}.lock', os.O_RDWR | os.O_CREAT, 0o666)


def _try_lock(domain_id: int, lock_dir: Path) -> Domain | None:
    fd = _lock_file(domain_id, lock_dir)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return Domain(domain_id, fd)


def hold(domain_id: int, *, lock_dir: Path = LOCK_DIR) -> Domain:
    """``domain_id``, locked if it is free (so :func:`allocate` and :func:`claim` elsewhere see
    it taken), else unlocked: the caller chose it and shares it knowingly."""
    return _try_lock(domain_id, lock_dir) or Domain(domain_id)


def holder(domain_id: int, *, lock_dir: Path = LOCK_DIR) -> int | None:
    """The pid holding ``domain_id``'s lock, from ``/proc/locks``; None if nobody does or the
    platform does not say."""
    try:
        inode = (lock_dir / f'{domain_id}.lock').stat().st_ino
        table = Path('/proc/locks').read_text()
    except OSError:
        return None
    for line in table.splitlines():
        f = line.split()
        # "1: FLOCK  ADVISORY  WRITE 1234 00:2e:56789 0 EOF" ("->" marks a waiter)
        if len(f) >= 6 and f[1] == 'FLOCK' and f[5].rsplit(':', 1)[-1] == str(inode):
            return int(f[4]) if f[4].isdigit() else None
    return None


def claim(domain_id: int, *, lock_dir: Path = LOCK_DIR) -> Domain:
    """``domain_id`` for a run that was told to use it (``ROS_DOMAIN_ID``): locked if free;
    shared, unlocked, if this process's parent holds it (it handed the domain down);
    :class:`DomainInUseError` if anyone else does."""
    lease = _try_lock(domain_id, lock_dir)
    if lease is not None:
        return lease
    pid = holder(domain_id, lock_dir=lock_dir)
    if pid is not None and pid == os.getppid():
        return Domain(domain_id)
    who = f' (pid {pid})' if pid is not None else ''
    raise DomainInUseError(f'ROS domain {domain_id} is in use by another run{who}')


def from_environment(environ=None) -> int | None:
    """The domain id ``ROS_DOMAIN_ID`` names (None when unset or empty, as in ROS 2);
    ValueError with one line if it is not a valid id (:func:`is_valid`)."""
    text = (os.environ if environ is None else environ).get('ROS_DOMAIN_ID', '').strip()
    if not text:
        return None
    try:
        domain_id = int(text)
    except ValueError:
        domain_id = -1
    if not is_valid(domain_id):
        raise ValueError(f'ROS_DOMAIN_ID must be in 0-101 or 215-232 (got {text!r})')
    return domain_id
