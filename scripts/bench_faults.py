#!/usr/bin/env python3
"""The fault benchmark's name of old: runs ``scripts/bench/bench_faults.py`` (its docstring) with the same arguments."""
import runpy
import sys
from pathlib import Path

if __name__ == "__main__":
    target = Path(__file__).resolve().parent / "bench" / "bench_faults.py"
    sys.argv[0] = str(target)
    runpy.run_path(str(target), run_name="__main__")
