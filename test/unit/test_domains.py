"""Domain claims (ftx8_interfaces_py.runtime.domains): ids held through flocks, unique across processes,
freed on release and on death; and the suite's own rules (tiers, the ros_domain fixture)."""
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from ftx8_interfaces_py.runtime import domains
from ftx8_interfaces_py.runtime.domains import DomainError, claim_domain, is_claimed


@pytest.fixture()
def lock_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(domains.LOCK_DIR_ENV, str(tmp_path / "locks"))
    return tmp_path / "locks"


def _holder(lo, hi):
    """A child process that claims one id in lo..hi, prints it and sleeps until killed."""
    code = ("import sys, time; from ftx8_interfaces_py.runtime.domains import claim_domain; "
            f"c = claim_domain({lo}, {hi}); print(c.id, flush=True); time.sleep(600)")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    return p, int(p.stdout.readline())


def test_claims_are_distinct_and_released(lock_dir):
    a, b = claim_domain(10, 12), claim_domain(10, 12)
    assert a.id != b.id and {a.id, b.id} <= {10, 11, 12}
    assert is_claimed(a.id) and is_claimed(b.id)
    c = claim_domain(10, 12)
    with pytest.raises(DomainError, match=r"every ROS_DOMAIN_ID in 10..12 is claimed"):
        claim_domain(10, 12)
    a.release()
    assert not is_claimed(a.id) and not a.held
    with claim_domain(10, 12) as d:
        assert d.id == a.id
    b.release(), c.release()


def test_another_process_holds_its_claim_until_it_dies(lock_dir):
    p, held = _holder(20, 21)
    try:
        assert is_claimed(held)
        with claim_domain(20, 21) as mine:
            assert mine.id != held  # the other process's id is skipped
        os.kill(p.pid, signal.SIGKILL)  # no clean-up: the kernel drops the lock with the process
        p.wait()
        t0 = time.monotonic()
        while is_claimed(held) and time.monotonic() - t0 < 10:
            time.sleep(0.01)
        assert not is_claimed(held)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_default_range_avoids_the_ephemeral_port_domains():
    # RTPS (Fast DDS defaults): unicast user port of participant i in domain d = 7400 + 250 d + 11 + 2 i;
    # Linux's ephemeral ports start at 32768: the highest domain claimed still fits 50 participants
    assert 7400 + 250 * domains.DOMAIN_MAX + 11 + 2 * 50 < 32768 and domains.DOMAIN_MIN >= 1
    with pytest.raises(DomainError, match="within 0..232"):
        claim_domain(0, 300)


def test_an_unusable_lock_dir_is_named(tmp_path, monkeypatch):
    f = tmp_path / "file"
    f.write_text("")
    monkeypatch.setenv(domains.LOCK_DIR_ENV, str(f / "sub"))
    with pytest.raises(DomainError, match="domain lock directory"):
        claim_domain()


def test_unit_tier_has_no_dds():
    import rclpy
    assert os.environ["ROS_DOMAIN_ID"] == "unit-tier-has-no-dds"
    with pytest.raises(AssertionError, match="mark it graph"):
        rclpy.init()


def test_no_test_hard_codes_a_domain():
    """Every domain id in the suite comes from the fixture: no literal ROS_DOMAIN_ID, domain_id= or
    --domain-id value in a test file."""
    import re
    here = Path(__file__).resolve().parents[1]  # test/: every tier's folder and the helpers
    pat = re.compile(r"(ROS_DOMAIN_ID\"?\]?\s*[=:]\s*\"?\d|domain_id\s*=\s*\d|--domain-id\",\s*\"\d|--domain\",\s*\"\d)")
    bad = []
    files = sorted(p for p in here.rglob("*.py") if p != Path(__file__).resolve() and "fixtures" not in p.parts)
    assert len(files) > 20, files  # the walk sees the suite
    for path in files:
        for i, line in enumerate(path.open(), 1):
            if pat.search(line):
                bad.append(f"{path.relative_to(here)}:{i}: {line.strip()}")
    assert not bad, bad
