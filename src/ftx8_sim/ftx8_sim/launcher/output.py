"""What the launcher prints of its children's lines: one prefix per line, the progress line, each
configuration error once, the free-running nodes' LOOP figures kept for the summary."""
from __future__ import annotations

import json
import sys
import threading

from .children import RECORDER_ERROR, own_prefix

CONFIG_ERROR = "invalid parameter, stopping:"
#: what --quiet still prints
ALARMS = ("ERROR", "FATAL", "invalid", "Traceback")


class NodeOutput:
    """``out(name, line)`` of every child (called from their reader threads, one line at a time)."""

    def __init__(self, quiet: bool, tty: bool | None = None):
        self.quiet = quiet
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.progress = ""   # the last progress line
        self.loops: list[dict] = []   # a free-running node's loop figures, at exit
        self._seen_config: set = set()
        self._lock = threading.Lock()

    def __call__(self, name: str, line: str) -> None:
        with self._lock:
            self._take(name, line)

    def _take(self, name: str, line: str) -> None:
        if line.startswith("LOOP "):
            self.loops.append(json.loads(line[5:]))
            return
        if CONFIG_ERROR in line and self._repeated(line):
            return
        if line.startswith("PROGRESS "):
            self._show_progress(line)
            return
        if self.quiet and not any(w in line for w in ALARMS):
            return
        if name == "record" and (RECORDER_ERROR in line or "cannot write (" in line):
            return  # a storage error: the launcher reports it itself, once
        line = own_prefix(name, line)
        if line is None:
            return
        sys.stderr.write(("\n" if self.tty and self.progress else "") + line + "\n")

    def _repeated(self, line: str) -> bool:
        """Every process of the run says the same configuration error once: print it once."""
        what = line.split(CONFIG_ERROR, 1)[1].strip()
        what = what.split(": ", 1)[1] if what.startswith("node ") and ": " in what else what
        if what in self._seen_config:
            return True
        self._seen_config.add(what)
        return False

    def _show_progress(self, line: str) -> None:
        kv = dict(p.split("=") for p in line.split()[1:])
        msg = f"t = {float(kv['t']):7.2f} / {float(kv['t_end']):.2f} s   real-time factor {float(kv['rtf']):.3f}"
        if self.tty:
            sys.stderr.write("\r" + msg)
        elif not self.quiet:
            sys.stderr.write(msg + "\n")
        self.progress = msg

    def end_progress(self) -> None:
        """End the progress line of a terminal."""
        if self.tty and self.progress:
            sys.stderr.write("\n")
