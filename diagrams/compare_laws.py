#!/usr/bin/env python3
"""Every law from one scenario's start: python diagrams/compare_laws.py [SCENARIO] [--out FIG.png] [--laws ...]."""

import sys

from drake_vs.compare_cli import main

if __name__ == "__main__":
    sys.exit(main())
