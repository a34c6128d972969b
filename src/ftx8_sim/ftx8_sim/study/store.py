"""A study's results directory: the append-only run log that makes it resumable, and the table.

``DIR/study.json``  the study as resolved (digest, parameters, runs count); a directory holds one
                    study: rerunning another study file into it is refused.
``DIR/runs.jsonl``  one line per finished run (``run`` id, the flat record, ``wall_s``, ``worker``),
                    appended and flushed to disk as each run finishes. On a rerun the runs already in
                    it are not run again; a line cut by a kill (no newline, not JSON) is dropped.
``DIR/samples.parquet``  the table, one row per run in run order: inputs, metrics, flags, error.
                    Written from the log (atomically), so it depends only on which runs finished,
                    never on the engine, the worker count or the finishing order. Wall times stay
                    in the log, not in the table, so the table of a study is the same file wherever
                    it ran.
"""
from __future__ import annotations

import fcntl
import json
import math
import os
from pathlib import Path
from typing import Sequence

from ftx8_interfaces_py.config import ConfigError

__all__ = ["RunLog", "DirLock", "check_study_dir", "write_table", "read_table", "COLUMNS_HEAD"]

#: identifying columns first, in this order
COLUMNS_HEAD = ("run", "sample", "point", "seed", "case", "controller")


class RunLog:
    """``DIR/runs.jsonl``: ``done`` (run id -> entry) after :meth:`load`; :meth:`append` per result."""

    def __init__(self, path):
        self.path = Path(path)
        self.done: dict[int, dict] = {}
        self.duplicates = 0
        self._fh = None

    def load(self) -> "RunLog":
        if not self.path.exists():
            return self
        data = self.path.read_bytes()
        good = 0
        pos = 0
        while pos < len(data):
            nl = data.find(b"\n", pos)
            if nl < 0:
                break  # a line cut by a kill: dropped
            line = data[pos:nl]
            try:
                e = json.loads(line)
                rid = int(e["run"])
            except (ValueError, KeyError, TypeError):
                break
            if rid in self.done:
                self.duplicates += 1
            else:
                self.done[rid] = e
            pos = good = nl + 1
        if good < len(data):
            with open(self.path, "r+b") as fh:
                fh.truncate(good)
        return self

    def append(self, entry: dict) -> None:
        if self._fh is None:
            self._fh = open(self.path, "a", encoding="utf-8")
        rid = int(entry["run"])
        if rid in self.done:  # never recorded twice
            self.duplicates += 1
            return
        self._fh.write(json.dumps(entry, allow_nan=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.done[rid] = entry

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


class DirLock:
    """An exclusive ``flock`` on ``DIR/.lock`` while a study runs into ``DIR``: a second
    ``montecarlo.py`` on the same directory is refused (ConfigError) instead of running the same
    runs again beside the first. Released when the process ends, however it ends."""

    def __init__(self, out: Path):
        self.path = Path(out) / ".lock"
        self.fh = None

    def __enter__(self) -> "DirLock":
        self.fh = open(self.path, "a")
        try:
            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.fh.close()
            self.fh = None
            raise ConfigError(f"{self.path.parent}: another study process is running into this directory") from None
        return self

    def __exit__(self, *exc) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None


def check_study_dir(out: Path, meta: dict) -> bool:
    """Create ``out`` or check it holds this study; returns True when resuming. ConfigError otherwise."""
    f = out / "study.json"
    if f.exists():
        try:
            old = json.loads(f.read_text())
        except ValueError as exc:
            raise ConfigError(f"{f}: unreadable ({exc}): choose a fresh --out") from None
        if old.get("digest") != meta["digest"]:
            raise ConfigError(f"{out}: holds another study (digest {old.get('digest')} from {old.get('study')}, "
                              f"this one {meta['digest']}): choose a fresh --out")
        return True
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out}: exists, is not empty and holds no study.json: choose a fresh --out")
    out.mkdir(parents=True, exist_ok=True)
    tmp = f.with_suffix(".tmp")
    tmp.write_text(json.dumps(meta, indent=2, default=repr) + "\n")
    os.replace(tmp, f)
    return False


def _rows(tasks: Sequence[dict], log: RunLog, param_names: Sequence[str]) -> list[dict]:
    rows = []
    for t in tasks:
        e = log.done.get(t["run"])
        if e is None:
            continue
        row = {k: t[k] for k in COLUMNS_HEAD}
        for n in param_names:
            row[n] = t["inputs"][n]
        row.update(e["record"])
        rows.append(row)
    return rows


#: columns whose type does not depend on the values present (all-null columns keep it)
_TYPES = {"seed": "int64", "error": "string", "diverged": "bool", "force_limit": "bool", "failsafe": "bool"}


def _column(values: list, name: str = ""):
    """(pyarrow type, values) for one column: bool, int, float, string; lists and others as JSON text."""
    # pyarrow (heavy) is imported only by the table's functions: a sweep (driver.execute) never needs it
    import pyarrow as pa

    if name in _TYPES:
        return getattr(pa, _TYPES[name] if _TYPES[name] != "bool" else "bool_")(), values
    present = [v for v in values if v is not None]
    if not present:
        return pa.float64(), [None if v is None else float("nan") for v in values]
    if all(isinstance(v, bool) for v in present):
        return pa.bool_(), values
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64(), values
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.float64(), [None if v is None else float(v) for v in values]
    if all(isinstance(v, str) for v in present):
        return pa.string(), values
    return pa.string(), [None if v is None else json.dumps(v) for v in values]


def write_table(path, tasks: Sequence[dict], log: RunLog, param_names: Sequence[str]) -> int:
    """Write the table of the finished runs (run order) to ``path`` (atomically); returns its rows."""
    import pyarrow as pa  # lazily, as in _column
    import pyarrow.parquet as pq

    rows = _rows(tasks, log, param_names)
    cols: dict[str, None] = dict.fromkeys(COLUMNS_HEAD)
    for n in param_names:
        cols[n] = None
    for r in rows:
        for k in r:
            cols.setdefault(k, None)
    arrays, fields = [], []
    for c in cols:
        typ, vals = _column([r.get(c) for r in rows], c)
        arrays.append(pa.array(vals, type=typ))
        fields.append(pa.field(c, typ))
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields))
    path = Path(path)
    tmp = path.with_suffix(".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return len(rows)


def read_table(path) -> list[dict]:
    """The rows of a ``samples.parquet`` as dicts (pyarrow)."""
    import pyarrow.parquet as pq  # lazily, as in _column
    return pq.read_table(path).to_pylist()


def finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
