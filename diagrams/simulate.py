#!/usr/bin/env python3
"""Simulates a scenario file: python diagrams/simulate.py [SCENARIO.yaml] [--out DIR] [--law LAW] [--duration S].

Writes DIR/trajectory.npz, DIR/summary.json and DIR/figures/*.png (see docs/simulating.md).
"""

import sys

from drake_vs.simulate_cli import main

if __name__ == "__main__":
    sys.exit(main())
