"""Shared command line of the study scripts in this folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from types import ModuleType

from flexarm.experiments import stderr_progress
from flexarm.parameters import load_parameters


def main(study: ModuleType) -> int:
    """Run one study module of :mod:`flexarm.experiments` with its FULL or QUICK settings."""
    parser = argparse.ArgumentParser(description=(study.__doc__ or "").splitlines()[0])
    parser.add_argument("--out", default="results", help="output folder (results/)")
    parser.add_argument("--quick", action="store_true", help="the study's QUICK settings")
    parser.add_argument("--params", help="TOML file overriding Table 2")
    args = parser.parse_args()
    settings = study.QUICK if args.quick else study.FULL
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study.run(load_parameters(args.params), settings, out, progress=stderr_progress)
    print(f"wrote {out}/ with the settings {settings}")
    return 0
