"""The ``flexarm`` command-line tool.

Each subcommand lives in its own module of this package and provides
``register(subparsers)``, which adds its parser and sets ``run=<callable(args) -> int>``.
Bad input raises :class:`flexarm.errors.FlexarmError`; :func:`main` turns it into one line on
stderr and exit status 2, never a traceback. An operating-system error that no writer turned
into an OutputError is also one line with status 2. SIGTERM and SIGHUP unwind the command like
Ctrl-C does (temporary files removed) and exit with status 128 + the signal number. Every
output a command writes is held back under a temporary name and moved into place when the
command succeeds (:func:`flexarm.tools.staged_outputs`): a failure leaves none of them, and
an output that exists is refused unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
from collections.abc import Iterator, Sequence

from flexarm._version import __version__
from flexarm.errors import FlexarmError

__all__ = ["Terminated", "main", "terminate_on_signals"]

#: Subcommand modules, in the order of the data flow, with their one-line help (each module's
#: ``register`` uses it; here it lets ``flexarm --help`` list them without importing them).
COMMAND_HELP = {
    "modes": "exact eigenfrequencies of the arm over elbow angles",
    "model": "closed-loop poles with the shoulder servo in the loop",
    "simulate": "simulate the noise-excitation experiment and write a log",
    "identify": "identify resonances of a log (H1, peaks, modal fit)",
    "calibrate": "fit physical parameters of the arm to identified frequencies",
    "shape": "input shapers scheduled on the elbow angle (ZV, ZVD, ZVDD, EI)",
    "reproduce": "reproduce the paper's figures, tables and report",
    "plan": "experiment planning: record length needed per mode and angle",
}


#: Example command lines that end each subcommand's ``--help`` (tests/test_cli_help.py parses
#: every one), then where its documentation is.
COMMAND_EXAMPLES = {
    "modes": ["flexarm modes --theta2 0:90:15",
              "flexarm modes --theta2 45 --shoulder free --n-modes 6 --format json",
              "flexarm modes --theta2 30 --method fem --n-elements 24"],
    "model": ["flexarm model --theta2 45",
              "flexarm model --theta2 45 --frf-csv frf.csv --band 0.05:20 --plot bode.png",
              "flexarm model --theta2 45 --kp2 43.9 --ss loop.npz --format json"],
    "simulate": ["flexarm simulate --theta2 45 --duration 600 --seed 1 --out arm45.csv",
                 "flexarm simulate --theta2 30 --kp2 43.9 --excite both --duration 300 "
                 "--seed 2 --out both.csv",
                 "flexarm simulate --params data/single_link_example.toml --kp 2 "
                 "--duration 300 --sample-rate 200 --band 0:60 --seed 1 --out link.csv "
                 "--sensor root_strain=link1:0.01:strain --record hub_angle"],
    "identify": ["flexarm identify arm45.csv --plot arm45.png",
                 "flexarm identify rig.csv --column time_s=t --accel-unit g --theta2 45",
                 "flexarm identify link.csv --params data/single_link_example.toml "
                 "--output root_strain --band 10:70 --n-peaks 2"],
    "calibrate": ["flexarm calibrate logs/ --free EI1,EI2",
                  "flexarm calibrate logs/ --free EI1,EI2,tip_mass2 --out calibration/ "
                  "--format json",
                  "flexarm calibrate link_logs/ --params data/single_link_example.toml "
                  "--free EI1 --channel root_strain --band 10:70 --n-peaks 2"],
    "reproduce": ["flexarm reproduce --quick --out report/",
                  "flexarm reproduce --out report/ --logs my_logs/"],
    "plan": ["flexarm plan --theta2 45 --durations 100,200,400 --seeds 8 --out plan/",
             "flexarm plan --theta2 45 --seeds 8 --scheduler tcp://127.0.0.1:8786",
             "flexarm plan --params data/single_link_example.toml --kp 2 --durations 30,60 "
             "--seeds 8 --sample-rate 200 --noise-band 0:60 --band 10:70 "
             "--sensor g=link1:0.01:strain --channel g --n-modes 2"],
    "shape": ["flexarm shape --theta2 0:90:15 --kp 8.7 --modes 1,2,3 --shaper zvd",
              "flexarm shape --params data/single_link_example.toml --theta2 0 --kp 2 "
              "--modes 1,2 --shaper ei --csv shapers.csv",
              "flexarm shape --from-log rig_0.csv rig_45.csv --modes 1,2 --shaper zvd"],
}
#: Where each subcommand's documentation is, in the source tree (README.md lists the pages).
COMMAND_DOCS = {"modes": "model.md", "model": "servo.md", "simulate": "log-format.md",
                "identify": "identification.md", "calibrate": "calibration.md",
                "reproduce": "model.md", "plan": "planning.md", "shape": "shaping.md"}


class _HelpFormatter(argparse.HelpFormatter):
    """The default layout with two changes: a paragraph whose lines start with two spaces
    (the examples) is kept as written, and a line is never broken inside a hyphenated word
    or path."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        import textwrap

        paragraphs = []
        for block in text.split("\n\n"):
            if block.startswith("  "):
                paragraphs.append("\n".join(indent + line for line in block.splitlines()))
            else:
                flat = self._whitespace_matcher.sub(" ", block).strip()
                paragraphs.append(textwrap.fill(flat, width, initial_indent=indent,
                                                subsequent_indent=indent,
                                                break_on_hyphens=False))
        return "\n\n".join(paragraphs)


def _installed_docs() -> str:
    """The folder where pip installs the documentation pages (pyproject's data-files)."""
    import sysconfig

    return os.path.join(sysconfig.get_path("data"), "share", "doc", "flexarm")


def _examples(name: str, parser: argparse.ArgumentParser) -> None:
    """End ``parser``'s help with its examples and where its documentation is."""
    lines = "\n".join(f"  {line}" for line in COMMAND_EXAMPLES[name])
    page = COMMAND_DOCS[name]
    docs = (f"Documentation: docs/{page} in the flexarm source tree, installed with the "
            f"package as {_installed_docs()}/{page} (README.md lists every page); the Python "
            "API's docstrings are installed with the package: python -m pydoc flexarm")
    epilog = f"examples:\n\n{lines}\n\n{docs}"
    if parser.epilog:
        epilog = f"{parser.epilog}\n\n{epilog}"
    parser.epilog = epilog
    parser.formatter_class = _HelpFormatter


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(commands: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered, or only ``commands`` (the
    others listed by name and help line, without importing their modules: start-up time)."""
    parser = _Parser(prog="flexarm", description=__doc__.splitlines()[0].replace("``", ""))
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, help_line in COMMAND_HELP.items():
        if commands is not None and name not in commands:
            sub.add_parser(name, help=help_line)
            continue
        importlib.import_module(f"flexarm.cli.{name}").register(sub)
        _examples(name, sub.choices[name])
    return parser


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option), if any."""
    first = next((word for word in argv if not word.startswith("-")), None)
    return first if first in COMMAND_HELP else None


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM or SIGHUP, so every ``with`` block unwinds (the
    atomic writers remove their temporary files) before the process exits."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP")
                 if hasattr(signal, name))


def _raise_terminated(signum: int, frame: object) -> None:
    for sig in _SIGNALS:  # a second signal must not interrupt the clean-up it starts
        signal.signal(sig, signal.SIG_IGN)
    raise Terminated(signum)


@contextlib.contextmanager
def terminate_on_signals() -> Iterator[None]:
    """While active, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread.

    The previous handlers are restored on exit. Outside the main thread (where Python
    cannot install handlers) nothing changes.
    """
    try:
        previous = {sig: signal.signal(sig, _raise_terminated) for sig in _SIGNALS}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the tool; returns the exit status (0 success, 2 bad input or an OS refusal,
    130 on Ctrl-C, 128 + N on signal N = SIGTERM or SIGHUP)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--version"]:  # answered without registering the subcommands (start-up time)
        print(f"flexarm {__version__}")
        return 0
    command = _command(argv)
    if command is None:  # --help, no command or an unknown one: no subcommand is imported
        build_parser(()).parse_args(argv)
    from flexarm.cli._common import held_progress, join_negative_values  # numpy: not for
    from flexarm.tools import staged_outputs  # --version

    args = build_parser((command,)).parse_args(join_negative_values(argv))
    try:
        # every output of the command is held back and moved into place when it succeeds
        with terminate_on_signals(), held_progress(), \
                staged_outputs(overwrite=getattr(args, "overwrite", False)):
            return int(args.run(args) or 0)
    except FlexarmError as exc:
        print(f"flexarm {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flexarm: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"flexarm: stopped by {signal.Signals(exc.signum).name}", file=sys.stderr)
        return 128 + exc.signum
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # last resort: an OS error no writer or reader named
        from flexarm.tools import os_error_message

        where = f"{exc.filename}: " if exc.filename else ""
        print(f"flexarm {args.command}: error: {where}{os_error_message(exc)}",
              file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
