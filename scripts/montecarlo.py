#!/usr/bin/env python3
"""Run a Monte Carlo (or grid, or Latin-hypercube) study of the Section 4 scenarios on Dask.

    scripts/montecarlo.py STUDY.yaml --out DIR [--scheduler ADDRESS] [--workers N]

The command line, its help (the study file's form, the outputs, the exit codes) and its checks:
ftx8_sim.cli.montecarlo; the study itself: ftx8_sim.study.
"""
import sys

from ftx8_sim.cli.montecarlo import main

if __name__ == "__main__":
    sys.exit(main())
