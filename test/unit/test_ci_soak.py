"""scripts/ci_soak.sh's main path on a stand-in repository (a real soak runs the whole suite N times):
fresh clones, .ci/run in each, PASS/FAIL and wall time per run, summary and exit status."""
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOAK = ROOT / "scripts" / "ci_soak.sh"


def _repo(tmp_path, script: str) -> Path:
    repo = tmp_path / "repo"
    (repo / ".ci").mkdir(parents=True)
    run = repo / ".ci" / "run"
    run.write_text("#!/usr/bin/env bash\n" + script)
    run.chmod(0o755)
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t", GIT_COMMITTER_NAME="t",
               GIT_COMMITTER_EMAIL="t@t")
    for cmd in (["git", "init", "-q", "-b", "main"], ["git", "add", "-A"], ["git", "commit", "-qm", "x"]):
        subprocess.run(cmd, cwd=repo, check=True, env=env)
    return repo


def _soak(repo, tmp_path, *args):
    return subprocess.run(["bash", str(SOAK), *args, "--repo", str(repo)], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, SOAK_DIR=str(tmp_path / "soak")))


def test_every_run_passing_exits_0_with_times(tmp_path):
    # each run must see a fresh clone: a file left by a previous run fails it
    repo = _repo(tmp_path, "test ! -e left && touch left && echo '3 passed in 0.1s'\n")
    r = _soak(repo, tmp_path, "3", "--busy")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count(": PASS") == 3 and "one CPU-bound process beside" in r.stdout
    assert "soak: 3 passed, 0 failed of 3; wall min" in r.stdout


def test_a_failing_run_is_reported_and_the_exit_is_non_zero(tmp_path):
    repo = _repo(tmp_path, "echo 'FAILED test/x.py::t - boom'; exit 1\n")
    r = _soak(repo, tmp_path, "2")
    assert r.returncode == 1
    assert r.stdout.count("FAIL (exit 1)") == 2 and "FAILED test/x.py::t - boom" in r.stdout
    assert (tmp_path / "soak" / "run-1.log").exists()


def test_bad_arguments_exit_2():
    r = subprocess.run(["bash", str(SOAK), "zero"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "N must be a positive integer" in r.stderr
    r = subprocess.run(["bash", str(SOAK)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "give N" in r.stderr
