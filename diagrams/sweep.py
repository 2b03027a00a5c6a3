#!/usr/bin/env python3
"""Runs a Monte Carlo sweep of the servo laws.

python diagrams/sweep.py SWEEP.yaml --out DIR [--trials N] [--workers N] [--scheduler ADDRESS]

Writes DIR/results.csv (one row per trial, appended as trials finish; an interrupted
sweep resumes), DIR/report.md and DIR/figures/*.png (see docs/sweeps.md).
"""

import sys

from drake_vs.sweep_cli import main

if __name__ == "__main__":
    sys.exit(main())
