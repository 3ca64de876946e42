"""Start-up (issue 14): `import flexarm` and building the CLI parser pull in no heavy library.

Each check runs a fresh interpreter, since this test process has long imported everything.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = ("matplotlib", "pandas", "control", "numba")

# Prints the heavy top-level packages present in sys.modules after running SNIPPET.
_PROBE = """
import json, sys
{snippet}
print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({heavy!r}))))
"""


def _heavy_after(snippet: str) -> list[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run = subprocess.run([sys.executable, "-c", _PROBE.format(snippet=snippet, heavy=HEAVY)],
                         capture_output=True, text=True, env=env, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


@pytest.mark.parametrize("snippet", [
    "import flexarm",
    "import flexarm; flexarm.__all__; dir(flexarm)",
    "import flexarm.cli; flexarm.cli.build_parser()",
    "import flexarm.cli; flexarm.cli.build_parser().format_help()",
    # the library modules themselves import the heavy libraries only when first used
    "import flexarm.statespace, flexarm.simulate, flexarm.identify.records, flexarm.identify",
], ids=["import", "dir", "build_parser", "help-text", "library-modules"])
def test_no_heavy_imports(snippet):
    assert _heavy_after(snippet) == []


def test_the_probe_can_fail():
    """The probe sees a heavy import when there is one (so an empty list means something)."""
    assert _heavy_after("import flexarm; flexarm.closed_loop") == []  # attribute only
    assert "control" in _heavy_after(
        "import flexarm; flexarm.closed_loop(flexarm.default_parameters(), 0.0, 8.7)")


def test_front_door_names_resolve():
    import flexarm
    import flexarm.move
    import flexarm.shaping
    from flexarm import compare, errors, identify, modes, parameters, simulate, statespace
    from flexarm.experiments import reproduce
    from flexarm.identify import lscf, records

    homes = {"compare_identification": compare, "identify_log": identify, "read_log": records,
             "read_measurement": records, "frf_estimate": identify, "lscf": lscf,
             "identify": identify, "calibrate": importlib.import_module("flexarm.calibrate"),
             "eigenfrequencies": modes, "system_modes": modes, "closed_loop": statespace,
             "closed_loop_poles": statespace, "simulate_experiment": simulate,
             "reproduce": reproduce, "ArmParameters": parameters,
             "default_parameters": parameters, "load_parameters": parameters,
             "scheduled_shaper": flexarm.shaping, "simulate_move": flexarm.move}
    for name in flexarm.__all__:
        home = homes.get(name, errors)
        if name in ("identify", "calibrate"):  # the package is its own entry point
            assert getattr(flexarm, name) is home and home.__entry_point__ is getattr(home, name)
            continue
        assert getattr(flexarm, name) is getattr(home, name), name
    assert set(homes) <= set(flexarm.__all__)
    assert list(flexarm.__all__) == sorted(flexarm.__all__)
    assert set(flexarm.__all__) <= set(dir(flexarm))
    with pytest.raises(AttributeError, match="no attribute 'frequencies'"):
        flexarm.frequencies  # noqa: B018


def test_top_level_help_imports_no_subcommand():
    """`flexarm --help` (and no command, or an unknown one) lists the subcommands from their
    help lines without importing any of them, nor numpy (0.29 s before, 0.04 s after)."""
    probe = ("import sys\nfrom flexarm.cli import main\n"
             "for argv in (['--help'], [], ['bogus']):\n"
             "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
             "print(sorted(m for m in sys.modules if m.startswith('flexarm.cli.') or m == "
             "'numpy'))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         env=env, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[-1] == "[]", run.stdout
    for name in ("modes", "model", "simulate", "identify", "calibrate", "reproduce", "plan"):
        assert f"    {name}" in run.stdout     # each listed with its help line


def test_every_subcommand_help_line_is_the_registered_one():
    """The help lines listed without importing the subcommands are the ones each registers."""
    from flexarm.cli import COMMAND_HELP, build_parser

    choices = build_parser()._subparsers._group_actions[0]._choices_actions
    assert {a.dest: a.help for a in choices} == COMMAND_HELP


@pytest.mark.parametrize("first", ["flexarm.identify", "flexarm.identify.spectra", "flexarm"],
                         ids=["package-first", "submodule-first", "front-first"])
def test_identify_on_the_front_door_is_the_callable_package(first):
    """``flexarm.identify`` is the package and, called, ``flexarm.identify.identify``: the
    same whichever is imported first (a fresh interpreter for each order)."""
    probe = (f"import importlib; importlib.import_module({first!r})\n"
             "import numpy as np, flexarm\n"
             "from flexarm.identify import identify, spectra\n"
             "rng = np.random.default_rng(1)\n"
             "u = rng.standard_normal(4000); y = np.convolve(u, [1.0, 0.5], 'same')\n"
             "a = flexarm.identify(u, y, 100.0, n_peaks=1, fit=False)\n"
             "b = identify(u, y, 100.0, n_peaks=1, fit=False)\n"
             "print(flexarm.identify.__name__, flexarm.identify.spectra is spectra,\n"
             "      [p.frequency_hz for p in a.peaks] == [p.frequency_hz for p in b.peaks],\n"
             "      flexarm.calibrate.calibrate is flexarm.calibrate.__entry_point__)")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         env=env, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["flexarm.identify", "True", "True", "True"]
