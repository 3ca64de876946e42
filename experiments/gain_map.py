"""Run the gain_map study alone: `python experiments/gain_map.py [--out DIR] [--quick]`.

Its settings live in one place, `flexarm.experiments.gain_map` (FULL and QUICK), which is also
what `flexarm reproduce` runs.
"""

import sys

from _run import main

from flexarm.experiments import gain_map

if __name__ == "__main__":
    sys.exit(main(gain_map))
