"""Run the figure3 study alone: `python experiments/figure3.py [--out DIR] [--quick]`.

Its settings live in one place, `flexarm.experiments.figure3` (FULL and QUICK), which is also
what `flexarm reproduce` runs.
"""

import sys

from _run import main

from flexarm.experiments import figure3

if __name__ == "__main__":
    sys.exit(main(figure3))
