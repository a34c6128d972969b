"""Unknown keys in a node's --params-file are errors: file, key and value named, exit 2.
rclpy keeps an override that no parameter declaration asks for unused, so a typo ran on the default."""
import subprocess
import sys

import pytest

from helpers.graph import LAUNCH, ROOT, env_for

pytestmark = [pytest.mark.graph, pytest.mark.parallel]  # lock-step / start-up only (test/conftest.py)


def _node(domain, *argv, timeout=60):
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=timeout,
                          env=env_for(domain), cwd=str(ROOT))


def test_typo_key_in_a_controller_nodes_params_file_stops_it(tmp_path, ros_domain):
    f = tmp_path / "typo.yaml"
    f.write_text("/**:\n  ros__parameters:\n    hold_S: 0.5\n")
    # vehicle.yaml as a params file too: the model files' own keys and values (lists included) are
    # accepted although the observer declares none of vehicle.*; only the typo is named
    r = _node(ros_domain, "-m", "ftx8_control.nodes.stages", "observer", "--ros-args", "--params-file",
              str(ROOT / "config" / "vehicle.yaml"), "--params-file", str(f))
    assert r.returncode == 2, r.stderr[-2000:]
    assert f"{f}: /**.ros__parameters.hold_S = 0.5: unknown parameter of node /observer" in r.stderr
    assert "did you mean hold_s" in r.stderr and "vehicle." not in r.stderr


def test_typo_in_a_nested_model_key_and_in_a_p_argument(tmp_path, ros_domain):
    f = tmp_path / "control.yaml"
    src = (ROOT / "config" / "control.yaml").read_text()
    f.write_text(src.replace("      K_tau: 5.0", "      K_tua: 5.0", 1))
    r = _node(ros_domain, "-m", "ftx8_control.nodes.stages", "observer", "--ros-args", "--params-file", str(f),
              "-p", "max_age:=0.5")
    assert r.returncode == 2, r.stderr[-2000:]
    # the node declares observer.K_tau from the config files; the file's misspelt one is named
    assert f"{f}: observer.ros__parameters.observer.K_tua = 5.0: unknown parameter of node /observer" in r.stderr
    assert "-p max_age:=0.5 = 0.5: unknown parameter" in r.stderr


def test_the_launchers_own_run_file_has_no_unknown_key(tmp_path, ros_domain):
    """The check must not refuse what launch.py passes every node (run file with /**, /**/ftx8_sim,
    /**/admittance sections) in a namespace."""
    r = subprocess.run([sys.executable, str(LAUNCH), "--domain-id", str(ros_domain), "--t-end", "0.2", "--quiet",
                        "--single-process"], capture_output=True, text=True, timeout=180, env=env_for(ros_domain),
                       cwd=str(ROOT))
    assert r.returncode == 0, r.stderr[-3000:]


# --- storage errors of the recording scripts, through the graph ---------------------------

def _limited(limit: int):
    import resource
    import signal

    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # inherited across exec: write fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_record_py_on_a_full_disk_exits_2_in_one_line_and_the_bag_recovers(tmp_path, ros_domain):
    from ftx8_interfaces_py.bag import open_bag, recover

    from ftx8_sim.bench.bag import wait_for_line

    bag = tmp_path / "rec"
    rec = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "record.py"), "/bench/t0", "/bench/t1", "-o",
                            str(bag)], env=env_for(ros_domain), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                           preexec_fn=_limited(60_000))
    pub = None
    try:
        assert wait_for_line(rec, "[record] writing", 60), "recorder did not start"
        pub = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "bench" / "bench_bag.py"), "publish", "--rate", "1000",
                                "--topics", "2", "--count", "20000"], env=env_for(ros_domain),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rc = rec.wait(timeout=120)  # it stops by itself when the file reaches the limit
        err = rec.stderr.read().decode()
    finally:
        for p in (rec, pub):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    assert rc == 2, err[-2000:]
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if "error" in ln.lower() and "RTPS" not in ln]
    assert len(lines) == 1, lines
    mcap = next(bag.glob("*.mcap"))
    assert lines[0].startswith(f"record.py: error: {mcap}: cannot write (File too large, EFBIG); recording stopped: the ")
    flushed = int(lines[0].split("recording stopped: the ")[1].split()[0])
    out, n, why = recover(bag, tmp_path / "fixed")
    assert n >= flushed > 0 and open_bag(out).message_count == n
    assert "torn last record" in why


def test_launch_record_into_an_unwritable_directory_exits_2_naming_it(tmp_path, ros_domain):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    r = subprocess.run([sys.executable, str(LAUNCH), "--domain-id", str(ros_domain), "--t-end", "0.2", "--quiet",
                        "--record", str(blocker / "bag")], capture_output=True, text=True, timeout=180,
                       env=env_for(ros_domain), cwd=str(ROOT))
    assert r.returncode == 2, r.stderr[-3000:]
    assert f"ftx8 launch: error: {blocker / 'bag'}: cannot create bag directory (Not a directory)" in r.stderr
    assert r.stderr.count("cannot create bag directory") == 1 and "Traceback" not in r.stderr


def test_launch_record_on_a_full_disk_exits_2_and_keeps_the_flushed_steps(tmp_path, ros_domain):
    from ftx8_interfaces_py.bag import open_bag, recover

    bag = tmp_path / "run"
    r = subprocess.run([sys.executable, str(LAUNCH), "--domain-id", str(ros_domain), "--t-end", "20", "--quiet",
                        "--single-process", "--record", str(bag)], capture_output=True, text=True, timeout=300,
                       env=env_for(ros_domain), cwd=str(ROOT), preexec_fn=_limited(300_000))
    assert r.returncode == 2, r.stderr[-3000:]
    assert "Traceback" not in r.stderr
    mcap = next(bag.glob("*.mcap"))
    assert f"ftx8 launch: error: {mcap}: cannot write (File too large, EFBIG); recording stopped" in r.stderr
    assert r.stderr.count("cannot write (File too large") == 1, r.stderr[-3000:]
    out, n, why = recover(bag, tmp_path / "fixed")
    assert n > 0 and open_bag(out).message_count == n
