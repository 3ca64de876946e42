"""``python -m flexarm`` runs the command-line tool."""

import sys

from flexarm.cli import main

sys.exit(main())
