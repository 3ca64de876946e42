"""Run the input-shaping study alone: `python experiments/shaping.py [--out DIR] [--quick]`.

Its settings live in one place, `flexarm.experiments.shaping_study` (FULL and QUICK), which is
also what `flexarm reproduce` runs.
"""

import sys

from _run import main

from flexarm.experiments import shaping_study

if __name__ == "__main__":
    sys.exit(main(shaping_study))
