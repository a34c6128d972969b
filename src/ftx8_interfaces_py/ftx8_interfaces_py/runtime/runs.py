"""The running graphs, by name: ``launch.py`` records each run here, so the tools join it with
``--run latest`` (or ``--run RUN_ID``) instead of a domain id.

A run is ``<runs dir>/<run_id>.json``: ``run_id``, ``domain`` (its ROS_DOMAIN_ID), ``namespace``,
``start`` (ISO 8601 UTC) and ``start_ns``, ``bag`` (the ``--record`` directory or null), ``pid``
(the launcher's) and what was launched (``scenario``, ``controller``, ``mode``). The launcher
removes its file at exit; a file whose launcher is gone (killed) is ignored and cleaned up. The
directory is ``$FTX8_RUN_DIR``, else ``<tmp>/ftx8-runs`` (one per machine, like the domain claims of
``domains``). Standard library only.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

__all__ = ["RunError", "runs_dir", "register", "unregister", "live_runs", "find_run", "join_run", "RUN_DIR_ENV"]

RUN_DIR_ENV = "FTX8_RUN_DIR"


class RunError(RuntimeError):
    """No running graph matches ``--run`` (the message lists those that do run)."""


def runs_dir() -> Path:
    return Path(os.environ.get(RUN_DIR_ENV) or Path(tempfile.gettempdir()) / "ftx8-runs")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def register(run_id: str, domain: int, namespace: str, bag=None, **info) -> Path:
    """Record a running graph (the launcher calls this once its domain is known); returns the file."""
    d = runs_dir()
    d.mkdir(parents=True, exist_ok=True)
    now = time.time_ns()
    rec = dict(run_id=run_id, domain=int(domain), namespace="/" + namespace.strip("/"),
               start=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(now / 1e9)), start_ns=now,
               bag=str(bag) if bag else None, pid=os.getpid(), **info)
    path = d / f"{run_id}.json"
    tmp = d / f".{run_id}.json.tmp"
    tmp.write_text(json.dumps(rec, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def unregister(path) -> None:
    try:
        Path(path).unlink()
    except FileNotFoundError:
        pass


def live_runs() -> list[dict]:
    """The recorded runs whose launcher is alive, newest first (stale files are removed)."""
    out = []
    d = runs_dir()
    for f in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            rec = json.loads(f.read_text())
            pid = int(rec["pid"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if _alive(pid):
            out.append(rec)
        else:
            unregister(f)
    return sorted(out, key=lambda r: r.get("start_ns", 0), reverse=True)


def _describe(runs) -> str:
    if not runs:
        return f"no ftx8 run is going on (none recorded in {runs_dir()}; start one with scripts/launch.py)"
    return "running: " + "; ".join(f"{r['run_id']} (domain {r['domain']}, {r['namespace']}, since {r['start']})"
                                   for r in runs)


def find_run(run: str = "latest") -> dict:
    """The run ``latest`` (the newest live one) or of id ``run`` (or a unique prefix of it)."""
    runs = live_runs()
    if run == "latest":
        if not runs:
            raise RunError(_describe(runs))
        return runs[0]
    hits = [r for r in runs if r["run_id"] == run] or [r for r in runs if r["run_id"].startswith(run)]
    if len(hits) != 1:
        raise RunError(f"--run {run!r}: {'ambiguous' if hits else 'no such run'}; {_describe(runs)}")
    return hits[0]


def join_run(run: str, namespace: str | None) -> tuple[dict, str]:
    """Set this process's ROS_DOMAIN_ID (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, as the
    launcher) to run ``run``'s, before rclpy starts; returns (the run, the namespace to use:
    ``namespace`` if given, else the run's)."""
    rec = find_run(run)
    os.environ["ROS_DOMAIN_ID"] = str(rec["domain"])
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return rec, namespace if namespace is not None else rec["namespace"]
