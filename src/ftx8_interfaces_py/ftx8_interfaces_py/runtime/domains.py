"""ROS_DOMAIN_ID claims: a domain id held through an advisory file lock, so that runs and test suites
started at the same time on one machine never share a domain.

A claim is ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``<lock dir>/<id>.lock``. The kernel drops the lock
when the holder closes the file or dies (SIGKILL included), so a crashed run leaves no stale claim.
Children do not inherit it (``subprocess`` closes inherited descriptors by default): the claim belongs
to the process that asked, for as long as it keeps the returned :class:`DomainClaim`.

Range: RTPS puts domain ``d`` on UDP ports from ``7400 + 250 d`` (participant ports above that).
Linux's ephemeral port range (``/proc/sys/net/ipv4/ip_local_port_range``, 32768-60999 by default)
covers the ports of domains 102-214, so a participant there can find its port taken by an unrelated
socket; the ROS 2 documentation ("The ROS_DOMAIN_ID") recommends 0-101 on Linux. Claims are made in
1..101 (0 is everybody's default domain).
"""
from __future__ import annotations

import errno
import fcntl
import os
import tempfile
from pathlib import Path

DOMAIN_MIN, DOMAIN_MAX = 1, 101
LOCK_DIR_ENV = "FTX8_DOMAIN_LOCK_DIR"


class DomainError(RuntimeError):
    """No domain id could be claimed (all taken, or the lock directory is unusable)."""


def lock_dir() -> Path:
    return Path(os.environ.get(LOCK_DIR_ENV) or Path(tempfile.gettempdir()) / "ftx8-domains")


class DomainClaim:
    """A claimed domain id; ``release()`` (or leaving the ``with`` block, or exiting) frees it."""

    def __init__(self, domain_id: int, fd: int, path: Path):
        self.id, self._fd, self.path = domain_id, fd, path

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> "DomainClaim":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"DomainClaim({self.id}{'' if self.held else ', released'})"


def _try(domain_id: int, d: Path) -> DomainClaim | None:
    path = d / f"{domain_id}.lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return None
        raise
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())  # who holds it, for a human looking
    return DomainClaim(domain_id, fd, path)


def claim_domain(lo: int = DOMAIN_MIN, hi: int = DOMAIN_MAX, start: int | None = None) -> DomainClaim:
    """Claim a free domain id in ``lo..hi``, scanning from ``start`` (default: by pid, so that
    processes started together try different ids first). Raises DomainError when all are held."""
    if not 0 <= lo <= hi <= 232:
        raise DomainError(f"domain range {lo}..{hi}: must lie within 0..232")
    d = lock_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
        try:
            d.chmod(0o1777)  # shared by every user's runs, like /tmp
        except PermissionError:
            pass
    except OSError as e:
        raise DomainError(f"domain lock directory {d}: {e.strerror}") from e
    n = hi - lo + 1
    first = (os.getpid() if start is None else start - lo) % n
    for i in range(n):
        try:
            c = _try(lo + (first + i) % n, d)
        except OSError as e:
            raise DomainError(f"domain lock {d}/{lo + (first + i) % n}.lock: {e.strerror}") from e
        if c is not None:
            return c
    raise DomainError(f"every ROS_DOMAIN_ID in {lo}..{hi} is claimed (locks in {d}); "
                      "stop a run or pass --domain-id")


def is_claimed(domain_id: int) -> bool:
    """True when some process holds ``domain_id`` (a probe: claims and releases at once if free)."""
    d = lock_dir()
    if not (d / f"{domain_id}.lock").exists():
        return False
    c = _try(domain_id, d)
    if c is None:
        return True
    c.release()
    return False
