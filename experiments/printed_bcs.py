"""Run the printed_bcs study alone: `python experiments/printed_bcs.py [--out DIR] [--quick]`.

Its settings live in one place, `flexarm.experiments.printed_bcs` (FULL and QUICK), which is also
what `flexarm reproduce` runs.
"""

import sys

from _run import main

from flexarm.experiments import printed_bcs

if __name__ == "__main__":
    sys.exit(main(printed_bcs))
