"""Overall progress with an ETA for the scripts that run many scenarios (scripts/reproduce.py, scripts/sweep.py).

:class:`RunProgress` is the ``progress(i, n, record)`` callback of ``ftx8_sim.reproduction.reproduce``
and ``ftx8_sim.sweep.run_sweep``. It prints the one-line summary of every finished run on stdout,
as before, and the overall progress with tqdm: on a terminal a bar on stderr (runs done / total,
elapsed, ETA) kept below those lines; otherwise (a log file, CI) the same figures at the end of
each run's line, so a log has them too.
"""
from __future__ import annotations

import sys
import time

from tqdm import tqdm

METER = "{desc}: {n}/{total} |{bar}| {elapsed} elapsed, ETA {remaining}"
PLAIN = "{n}/{total}, {elapsed} elapsed, ETA {remaining}"


class RunProgress:
    """``progress(i, n, record)`` callback: ``line(i, n, record)`` per run and tqdm's progress."""

    def __init__(self, line, desc: str = "runs", tty: bool | None = None):
        self.line, self.desc, self.bar = line, desc, None
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.t0 = time.monotonic()

    def __call__(self, i: int, n: int, rec: dict) -> None:
        text = self.line(i, n, rec)
        if not self.tty:
            meter = tqdm.format_meter(i, n, time.monotonic() - self.t0, bar_format=PLAIN)
            print(f"{text}  [{meter}]", flush=True)
            return
        if self.bar is None:
            self.bar = tqdm(total=n, desc=self.desc, unit="run", file=sys.stderr, dynamic_ncols=True,
                            bar_format=METER)
            self.bar.start_t -= time.monotonic() - self.t0  # elapsed counts from the start, not run 1
        self.bar.write(text, file=sys.stdout)
        sys.stdout.flush()
        self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
