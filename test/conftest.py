"""Suite-wide fixtures and tiers.

Tiers: a test marked ``graph`` (module ``pytestmark`` or per test) starts real rclpy / DDS; a test
marked ``sim`` runs whole scenarios through the batch runner (seconds each); every other test is
marked ``unit`` here. Neither unit nor sim tests have DDS: ``rclpy.init`` raises and
``ROS_DOMAIN_ID`` is set to a value that rcl refuses, so such a test that (directly or through a
script it starts) creates a ROS context fails instead of quietly joining a domain.

Domain ids: ``ros_domain`` (one per test) and ``ros_domains`` (a session-wide factory, for module
fixtures and tests that need several) hand out ids claimed through ``ftx8_interfaces_py.runtime.domains``:
an flock per id, so two tests, or two suites on one machine (CI beside a developer's run), never
share a domain. No test hard-codes one.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from ftx8_interfaces_py.runtime.domains import claim_domain

NO_DDS = "unit-tier-has-no-dds"  # rcl: "ROS_DOMAIN_ID is not an integral number"


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:  # before -m selects, so `-m unit` sees the marks set here
        if item.get_closest_marker("graph") is not None:
            # with pytest-xdist (--dist loadgroup): the graph tests whose outcome depends on timing
            # (free-running runs, wall-clock timeouts, schedulers, latency) run one after the other
            # on one worker ("graph"), the unit and sim tests on the others beside them. A graph test
            # marked ``parallel`` (lock-step runs, start-up refusals, packaging: its outcome is the
            # same on a loaded machine, only slower) may run on any worker, beside a "graph" one;
            # it goes with the rest of its module, so a module fixture is built once.
            if item.get_closest_marker("parallel") is not None:
                item.add_marker(pytest.mark.xdist_group("graph-" + item.module.__name__.rsplit(".", 1)[-1]))
            else:
                item.add_marker(pytest.mark.xdist_group("graph"))
        elif item.get_closest_marker("unit") is None and item.get_closest_marker("sim") is None:
            item.add_marker(pytest.mark.unit)
        _check_tier_folder(item)


TIERS = ("unit", "sim", "graph")


def _check_tier_folder(item) -> None:
    """Tests live in the folder of their tier (test/unit, test/sim, test/graph): a test whose marks
    say another tier (or two) stops the collection, naming it."""
    folder = Path(str(item.path)).resolve().relative_to(Path(__file__).resolve().parent).parts[0]
    if folder not in TIERS:
        return
    marked = [t for t in TIERS if item.get_closest_marker(t) is not None]
    if marked != [folder]:
        raise pytest.UsageError(f"{item.nodeid} is marked {marked} but lives in test/{folder}: "
                                f"move it to the folder of its tier")


@pytest.fixture(scope="session")
def ros_domains():
    """Factory: ``ros_domains()`` claims a fresh domain id, held until the session ends."""
    claims = []

    def take() -> int:
        c = claim_domain()
        claims.append(c)
        return c.id
    yield take
    for c in claims:
        c.release()


@pytest.fixture
def ros_domain(request):
    """A ROS_DOMAIN_ID no other test or suite on this machine holds, for this test only."""
    if request.node.get_closest_marker("graph") is None:
        raise pytest.UsageError(f"{request.node.nodeid} takes a ROS domain but is not marked graph")
    with claim_domain() as c:
        yield c.id


def _children() -> list[int]:
    import subprocess
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(os.getpid())], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


@pytest.fixture(autouse=True)
def _unit_tier_has_no_dds(request, monkeypatch):
    if request.node.get_closest_marker("graph") is not None:
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        before = set(_children())
        yield
        # a node, recorder or player left running would load the machine for every later test
        left = [pid for pid in _children() if pid not in before]
        if left:
            import signal
            from pathlib import Path
            names = [Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:120]
                     for pid in left if Path(f"/proc/{pid}/cmdline").exists()]
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                except (ProcessLookupError, ChildProcessError):
                    pass
            if any(names):  # zombies (already exited, not yet reaped) have no command line
                pytest.fail(f"{request.node.nodeid} left processes running (killed now): {names}")
        return
    monkeypatch.setenv("ROS_DOMAIN_ID", NO_DDS)
    try:
        import rclpy
    except ImportError:
        yield
        return

    def refuse(*a, **k):
        raise AssertionError(f"{request.node.nodeid} is a unit test but called rclpy.init: mark it graph")
    monkeypatch.setattr(rclpy, "init", refuse)
    yield
