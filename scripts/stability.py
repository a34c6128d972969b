#!/usr/bin/env python3
"""Linearise the whole closed loop about the hold in contact and print its dominant modes.

    scripts/stability.py [--case zb] [--controller aa] [--alpha A] [--t-hold 23]
    scripts/stability.py --sweep control.yaml:position.position.Gamma_Theta --values 2 5 10 12.5 15

The command line, its help and its checks: ftx8_sim.cli.stability; the library: ftx8_sim.linearise.
"""
import sys

from ftx8_sim.cli.stability import main

if __name__ == "__main__":
    sys.exit(main())
