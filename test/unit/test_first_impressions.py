"""What a user sees first: one prefix per launcher line, progress with an ETA, a runnable hint."""
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_launcher_gives_each_line_one_prefix_and_drops_the_per_topic_lines():
    from ftx8_sim.launcher.children import own_prefix
    assert own_prefix("ftx8_sim", "[INFO] started") == "[ftx8_sim] [INFO] started"
    assert own_prefix("record", "[record] writing bags/x/x_0.mcap") == "[record] writing bags/x/x_0.mcap"
    assert own_prefix("record", "[record] recording /ftx8/odom (nav_msgs/msg/Odometry)") is None
    assert own_prefix("record", "Traceback (most recent call last):") == "[record] Traceback (most recent call last):"


def test_run_progress_gives_elapsed_and_eta_on_each_line_in_a_log(capsys):
    from ftx8_sim.progress import RunProgress
    with RunProgress(lambda i, n, r: f"run {i} of {n}: {r['x']}", tty=False) as bar:
        for i in range(1, 4):
            bar(i, 3, {"x": i * 10})
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split("  [")[0] for ln in lines] == ["run 1 of 3: 10", "run 2 of 3: 20", "run 3 of 3: 30"]
    for i, ln in enumerate(lines, 1):
        assert re.search(rf"\[{i}/3, \d\d:\d\d elapsed, ETA \d\d:\d\d\]$", ln), ln


def test_run_progress_draws_a_tqdm_bar_on_a_terminal(capsys):
    from ftx8_sim.progress import RunProgress
    with RunProgress(lambda i, n, r: f"run {i}", desc="sweep", tty=True) as bar:
        bar(1, 2, {})
        bar(2, 2, {})
    out, err = capsys.readouterr()
    assert out.splitlines() == ["run 1", "run 2"]
    assert "sweep: 2/2" in err and "ETA" in err


def test_make_run_hint_names_the_venv_python():
    text = (ROOT / "Makefile").read_text()
    hint = [ln for ln in text.splitlines() if "scripts/bag.py info" in ln]
    assert hint and all("$(PY) scripts/bag.py info" in ln for ln in hint)
    # make expands $(PY) to .venv/bin/python: the printed command runs from the repo root as is
    out = subprocess.run(["make", "-n", "run"], capture_output=True, text=True, cwd=ROOT).stdout
    assert ".venv/bin/python scripts/bag.py info bags/run-" in out


def test_launch_live_view_flags():
    import pytest
    from ftx8_sim.launcher.args import parse
    assert parse(["--foxglove"]).foxglove == 8765
    assert parse(["--foxglove", "9000"]).foxglove == 9000
    assert parse([]).foxglove is None
    a = parse(["--record", "b", "--scene"])
    assert a.scene and str(a.record) == "b"
    for bad in (["--scene"], ["--foxglove", "70000"]):
        with pytest.raises(SystemExit) as e:
            parse(bad)
        assert e.value.code == 2
