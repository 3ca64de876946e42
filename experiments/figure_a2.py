"""Run the figure_a2 study alone: `python experiments/figure_a2.py [--out DIR] [--quick]`.

Its settings live in one place, `flexarm.experiments.figure_a2` (FULL and QUICK), which is also
what `flexarm reproduce` runs.
"""

import sys

from _run import main

from flexarm.experiments import figure_a2

if __name__ == "__main__":
    sys.exit(main(figure_a2))
