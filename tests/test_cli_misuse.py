"""The CLI misuse corpus (issue 8): every way a user was seen to go wrong, and more.

Each case runs ``python -m flexarm ...`` in a folder of its own that holds copies of small
inputs (one short simulated log shared by the session, a parameter file, the malformed logs
of ``tests/data/malformed``) and checks what a user sees:

* exit status 2;
* exactly one line on stderr, ``flexarm CMD: error: ...``, naming the file, field or option
  and the problem (a regex per case);
* no ``Traceback`` anywhere (stdout or stderr);
* every file in the folder byte-identical afterwards and no new file, hidden temporaries
  included.

How a case runs: the test process has already imported flexarm, so a case is a ``fork`` of it
that runs ``flexarm.__main__`` exactly as ``python -m flexarm`` would (own stdout/stderr file
descriptors, own exit status, any uncaught exception printed as the interpreter prints it),
with a 4 GiB address-space limit. This costs ~0.1 s a case where a fresh interpreter costs
~1.7 s (the CLI's imports). A few cases (``REAL``) also run in a real subprocess, and a
signal test does, so the shortcut cannot hide what only a fresh interpreter shows.

A second, smaller group (``ACCEPTED``) holds misuse that must *not* be refused: negative
angle lists, ``--ignore-column``, a log in g without a unit (accepted, with the assumption
said), extreme but finite scales; those exit 0 with valid JSON and leave inputs alone.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
import re
import resource
import runpy
import shutil
import signal
import stat
import subprocess
import sys
import time
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
MALFORMED = REPO / "tests" / "data" / "malformed"
#: Address-space limit of a case [bytes]: a run that tries to allocate 745 GiB fails fast
#: instead of taking the machine down; every legitimate case here needs < 1 GiB.
MEMORY_LIMIT = 4 * 2**30
#: Wall time allowed to one case [s] (the slowest legitimate refusal here takes < 15 s).
CASE_TIMEOUT = 30.0

# --------------------------------------------------------------------------------------------
# Running the CLI


@dataclasses.dataclass(frozen=True)
class Run:
    status: int
    stdout: str
    stderr: str
    seconds: float


def _child(argv: list[str], cwd: Path, out: Path, err: Path,
           target: Callable[[], None] | None = None) -> None:  # pragma: no cover
    """Body of a forked case: ``python -m flexarm ARGV`` in ``cwd``; never returns."""
    code = 1
    try:
        os.chdir(cwd)
        fd_out = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        fd_err = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(fd_out, 1)
        os.dup2(fd_err, 2)
        os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
        sys.stdin = open(0, closefd=False)
        sys.stdout = open(1, "w", closefd=False)
        sys.stderr = open(2, "w", closefd=False)
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        for name in ("SIGTERM", "SIGINT", "SIGHUP"):  # what pytest changed, back to defaults
            signal.signal(getattr(signal, name), signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        # the warnings machinery of a fresh interpreter, not pytest's: pytest records
        # warnings (catch_warnings(record=True) replaces the function that prints them), so
        # the module is re-executed to get the printing function back, then the filters reset
        importlib.reload(warnings)
        warnings.resetwarnings()
        for action, category in (("ignore", DeprecationWarning),
                                 ("ignore", PendingDeprecationWarning),
                                 ("ignore", ImportWarning), ("ignore", ResourceWarning)):
            warnings.simplefilter(action, category)
        from flexarm import tools

        tools.forget_inputs()  # the test process's own reads are not this run's inputs
        sys.argv = ["flexarm", *argv]
        try:
            if target is None:
                runpy.run_module("flexarm", run_name="__main__", alter_sys=True)
            else:
                target()
            code = 0
        except SystemExit as exc:
            if exc.code is None:
                code = 0
            elif isinstance(exc.code, int):
                code = exc.code
            else:
                print(exc.code, file=sys.stderr)
                code = 1
        except BaseException:  # what the interpreter would print for an uncaught exception
            traceback.print_exc()
            code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        os._exit(code)


def run_forked(argv: list[str], cwd: Path, scratch: Path,
               target: Callable[[], None] | None = None) -> Run:
    out, err = scratch / "stdout", scratch / "stderr"
    sys.stdout.flush()
    sys.stderr.flush()
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        _child(argv, cwd, out, err, target)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() - start > CASE_TIMEOUT:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail(f"flexarm {' '.join(argv)}: still running after {CASE_TIMEOUT} s")
        time.sleep(0.01)
    code = os.waitstatus_to_exitcode(status)
    return Run(code, out.read_text(errors="replace"), err.read_text(errors="replace"),
               time.monotonic() - start)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    env["MPLBACKEND"] = "Agg"
    return env


def _limit_memory() -> None:  # pragma: no cover - runs in the child
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_subprocess(argv: list[str], cwd: Path) -> Run:
    start = time.monotonic()
    try:
        result = subprocess.run([sys.executable, "-m", "flexarm", *argv], cwd=cwd, env=_env(),
                                capture_output=True, text=True, errors="replace",
                                timeout=CASE_TIMEOUT, preexec_fn=_limit_memory)
    except subprocess.TimeoutExpired:  # run() has killed it
        pytest.fail(f"flexarm {' '.join(argv)}: still running after {CASE_TIMEOUT} s")
    return Run(result.returncode, result.stdout, result.stderr, time.monotonic() - start)


# --------------------------------------------------------------------------------------------
# The folder a case runs in


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder`` (hidden ones too): kind and content digest or target."""
    entries: dict[str, tuple] = {}
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            path = Path(root) / name
            info = path.lstat()
            rel = str(path.relative_to(folder))
            if stat.S_ISLNK(info.st_mode):
                entries[rel] = ("link", os.readlink(path))
            elif stat.S_ISREG(info.st_mode):
                entries[rel] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
            elif stat.S_ISDIR(info.st_mode):
                entries[rel] = ("dir",)
            else:  # a FIFO, a socket: never opened (a FIFO would block)
                entries[rel] = ("special", stat.S_IFMT(info.st_mode))
    return entries


def make_read_only(folder: Path) -> None:
    """A folder nobody may write to, root included (chmod alone does not stop root)."""
    folder.mkdir(exist_ok=True)
    folder.chmod(0o555)
    if os.geteuid() == 0:
        result = subprocess.run(["chattr", "+i", str(folder)], capture_output=True)
        if result.returncode != 0:
            pytest.skip("running as root and chattr +i is not available: no read-only folder")


def release(folder: Path) -> None:
    """Undo :func:`make_read_only` so that the tmp folder can be removed."""
    for path in folder.rglob("*"):
        if path.is_dir() and not path.is_symlink():
            if os.geteuid() == 0:
                subprocess.run(["chattr", "-i", str(path)], capture_output=True)
            path.chmod(0o755)


# --------------------------------------------------------------------------------------------
# Inputs: one short simulated log for the whole session, and files derived from it

THETA2_DEG = 30.0
LOG_SECONDS = 120.0
LOG_RATE_HZ = 100.0


@pytest.fixture(scope="session")
def base_log(tmp_path_factory) -> Path:
    """A 120 s virtual log at 30 deg and 100 Hz, written with the API (0.2 s to simulate)."""
    from flexarm import default_parameters
    from flexarm.simulate import simulate_experiment

    path = tmp_path_factory.mktemp("misuse-inputs") / "log.csv"
    experiment = simulate_experiment(default_parameters(), np.radians(THETA2_DEG), kp=8.7,
                                     duration_s=LOG_SECONDS, sample_rate_hz=LOG_RATE_HZ, seed=1)
    experiment.to_log(path)
    from flexarm import tools

    tools.forget_inputs()
    return path


def _split(text: str) -> tuple[list[str], list[str], list[list[str]]]:
    """(metadata lines, header fields, data rows) of a log written by flexarm."""
    lines = text.splitlines()
    meta = [line for line in lines if line.startswith("#")]
    body = [line for line in lines if not line.startswith("#")]
    return meta, body[0].split(","), [row.split(",") for row in body[1:]]


def _join(meta: list[str], header: list[str], rows: list[list[str]]) -> str:
    return "\n".join([*meta, ",".join(header), *(",".join(r) for r in rows)]) + "\n"


def derived(name: str, change: Callable[[list[str], list[str], list[list[str]]], tuple],
            ) -> Callable[[Path], None]:
    """A prepare step writing ``name`` as the session log changed by ``change``."""

    def prepare(folder: Path) -> None:
        meta, header, rows = _split((folder / "log.csv").read_text())
        (folder / name).write_text(_join(*change(meta, header, rows)))

    return prepare


def scaled(column: int, factor: float):
    def change(meta, header, rows):
        return meta, header, [[*r[:column], repr(float(r[column]) * factor), *r[column + 1:]]
                              for r in rows]
    return change


def constant(column: int, value: str):
    def change(meta, header, rows):
        return meta, header, [[*r[:column], value, *r[column + 1:]] for r in rows]
    return change


def no_metadata(meta, header, rows):
    return [], header, rows


def raw_bytes(name: str, make: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def prepare(folder: Path) -> None:
        (folder / name).write_bytes(make((folder / "log.csv").read_bytes()))
    return prepare


def _after_first_row(data: bytes, insert: bytes) -> bytes:
    header_end = data.index(b"time_s")
    first_row_end = data.index(b"\n", data.index(b"\n", header_end) + 1)
    return data[:first_row_end + 1] + insert + data[first_row_end + 1:]


def _replace_cell(data: bytes, row: int, column: int, cell: bytes) -> bytes:
    lines = data.split(b"\n")
    start = next(i for i, line in enumerate(lines) if line.startswith(b"time_s")) + 1 + row
    fields = lines[start].split(b",")
    fields[column] = cell
    lines[start] = b",".join(fields)
    return b"\n".join(lines)


def text_file(name: str, content: str) -> Callable[[Path], None]:
    def prepare(folder: Path) -> None:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(content)
    return prepare


def folder(name: str) -> Callable[[Path], None]:
    return lambda base: (base / name).mkdir()


def read_only(name: str) -> Callable[[Path], None]:
    return lambda base: make_read_only(base / name)


def fifo(name: str) -> Callable[[Path], None]:
    return lambda base: os.mkfifo(base / name)


def copy_malformed(name: str) -> Callable[[Path], None]:
    return lambda base: shutil.copy(MALFORMED / name, base / name)


def logs_folder(*files: tuple[str, Callable[[str], str]]) -> Callable[[Path], None]:
    """``mylogs/`` holding files made from the session log's text (empty: an empty folder)."""

    def prepare(base: Path) -> None:
        (base / "mylogs").mkdir()
        text = (base / "log.csv").read_text()
        for name, make in files:
            (base / "mylogs" / name).write_text(make(text))
    return prepare


def _without_angle(text: str) -> str:
    return "".join(line for line in text.splitlines(True)
                   if not line.startswith("# elbow_angle_deg"))


PARAMS = "[link2]\ntip_mass = 0.3\n"  # a valid override: a lighter payload
#: Frequencies of Table 2 (exact, clamped shoulder, 4 digits) at 0 and 90 deg, as a calibration
#: table; CAL_CSV_FAR the same 10 % higher (an arm no offset can make).
CAL_CSV = ("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n0,,1,0.1792,0.0002\n"
           "0,,2,0.9251,0.001\n0,,3,4.5052,0.005\n90,,1,0.2235,0.0002\n"
           "90,,2,0.6342,0.0007\n90,,3,4.426,0.005\n")
CAL_CSV_FAR = ("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n0,,1,0.1971,0.0002\n"
               "0,,2,1.0176,0.001\n0,,3,4.9557,0.005\n90,,1,0.2459,0.0002\n"
               "90,,2,0.6976,0.0007\n90,,3,4.8686,0.005\n")


# --------------------------------------------------------------------------------------------
# The corpus


@dataclasses.dataclass(frozen=True)
class Case:
    id: str
    argv: tuple[str, ...]
    pattern: str  # what the one stderr line must say (after "flexarm CMD: error: ")
    prepare: tuple[Callable[[Path], None], ...] = ()
    forbid: str | None = None  # what it must not say
    max_seconds: float | None = None  # refused in bounded time


def case(id, argv, pattern, *prepare, forbid=None, max_seconds=None) -> Case:
    return Case(id, tuple(argv.split()) if isinstance(argv, str) else tuple(argv), pattern,
                tuple(prepare), forbid, max_seconds)


def with_channels(*header_lines: str):
    """The session log with two more response columns, elbow_accel_m_s2 (m/s^2 by its name)
    and mid1_v (a voltage), and extra header lines."""
    def change(meta, header, rows):
        return ([*meta, *header_lines], [*header, "elbow_accel_m_s2", "mid1_v"],
                [[*r, repr(0.5 * float(r[2])), repr(0.01 * float(r[2]))] for r in rows])
    return change


THREE = "--output tip_accel_m_s2,elbow_accel_m_s2,mid1_v --sensitivity mid1_v=100mV/g"
#: (id, file, options, message) of the channel options' refusals; multi.csv is the session
#: log with two more channels (with_channels).
CHANNEL_CASES = [
    ("unknown-column", "multi.csv", "--output tip_accel_m_s2 --output nosuch",
     r"multi\.csv: line \d+: output channel 'nosuch': no such column in the header"),
    ("sensitivity-unit", "multi.csv", "--output mid1_v --sensitivity mid1_v=100mV/psi",
     r"--sensitivity.*per 'psi'"),
    ("sensitivity-zero", "multi.csv", "--output mid1_v --sensitivity mid1_v=0mV/g",
     r"--sensitivity.*'0mV/g'.*> 0"),
    ("sensitivity-negative", "multi.csv", "--output mid1_v --sensitivity=mid1_v=-5mV/g",
     r"--sensitivity.*'-5mV/g'.*> 0"),
    ("sensitivity-no-number", "multi.csv", "--output mid1_v --sensitivity mid1_v=mV/g",
     r"--sensitivity.*'mV/g' is not a sensitivity"),
    ("sensitivity-not-a-channel", "multi.csv", f"{THREE} --sensitivity nosuch=100mV/g",
     r"--sensitivity nosuch=100mV/g: 'nosuch' is not one of the channels"),
    ("sensitivity-given-twice", "multi.csv", f"{THREE} --sensitivity mid1_v=10mV/g",
     r"--sensitivity mid1_v=\.\.\.: given twice"),
    ("sensitivity-without-outputs", "log.csv", "--sensitivity tip_accel_m_s2=100mV/g",
     r"--sensitivity tip_accel_m_s2=100mV/g: 'tip_accel_m_s2' is not one of the channels"),
    ("input-sensitivity-per-g", "multi.csv", f"{THREE} --sensitivity voltage_v=1V/g",
     r"--sensitivity voltage_v=1V/g: the input's sensitivity is per N"),
    ("output-sensitivity-per-newton", "multi.csv",
     "--output mid1_v,elbow_accel_m_s2 --sensitivity mid1_v=2mV/N",
     r"--sensitivity mid1_v=2mV/N: an output's sensitivity is per g or m/s\^2"),
    ("sensitivity-on-an-acceleration", "multi.csv",
     f"{THREE} --sensitivity tip_accel_m_s2=100mV/g",
     r"multi\.csv: column 'tip_accel_m_s2' states unit 'm/s\^2', but a sensitivity converts"),
    ("volts-without-sensitivity", "multi.csv",
     "--output tip_accel_m_s2,mid1_v --ignore-column elbow_accel_m_s2",
     r"multi\.csv: channel 'mid1_v': its name 'mid1_v' says unit 'V', not an acceleration "
     r"unit.*--sensitivity mid1_v=100mV/g"),
    ("position-beyond-link", "multi.csv", f"{THREE} --position elbow_accel_m_s2=link1:0.9",
     r"--position elbow_accel_m_s2=link1:0\.9: 0\.9 m is beyond link 1 \(0\.5 m and its tip "
     r"offset 0\.041 m\)"),
    ("position-link-3", "multi.csv", f"{THREE} --position mid1_v=link3:0.1",
     r"--position.*'link3:0\.1': the arm has links 1 and 2"),
    ("position-negative", "multi.csv", f"{THREE} --position mid1_v=link1:-0.1",
     r"--position.*'link1:-0\.1'.*>= 0"),
    ("position-syntax", "multi.csv", f"{THREE} --position mid1_v=0.25",
     r"--position.*'0\.25' is not a position linkN:X"),
    ("position-of-the-input", "multi.csv", f"{THREE} --position voltage_v=link1:0.1",
     r"--position voltage_v: the input has no sensor position"),
    ("position-given-twice", "multi.csv",
     f"{THREE} --position mid1_v=link1:0.1 --position mid1_v=link1:0.2",
     r"--position mid1_v=\.\.\.: given twice"),
    ("duplicate-output", "multi.csv", "--output tip_accel_m_s2,tip_accel_m_s2",
     r"multi\.csv: --output tip_accel_m_s2: channel given twice"),
    ("output-is-the-input", "multi.csv", "--input voltage_v --output voltage_v",
     r"--output voltage_v: is also the input \(--input voltage_v\)"),
    ("output-is-the-input-by-name", "multi.csv", "--output tip_accel_m_s2,voltage_v",
     r"multi\.csv: line \d+: column 'voltage_v' is both an output channel and the input"),
    ("output-is-the-time", "multi.csv", "--output time_s",
     r"column 'time_s' is both an output channel and the time"),
    ("output-ignored", "multi.csv", "--output mid1_v --ignore-column mid1_v",
     r"column 'mid1_v' is both an output channel and ignored"),
    ("three-inputs", "multi.csv", "--input a,b,c", r"--input a,b,c: at most two inputs"),
    ("input-and-column", "multi.csv", "--input mid1_v --column voltage_v=voltage_v",
     r"--input mid1_v: voltage_v is already --column voltage_v=voltage_v"),
    ("empty-output-name", "multi.csv", "--output tip_accel_m_s2,", r"--output.*none empty"),
    ("several-outputs-lscf", "multi.csv", f"{THREE} --method lscf",
     r"several response channels take the default --method peaks"),
    ("several-outputs-impact", "multi.csv", f"{THREE} --window force",
     r"several response channels take the default --method peaks"),
    ("header-sensitivity", "hdr.csv", "",
     r"hdr\.csv: line \d+: metadata sensitivity\.mid1_v: .*per 'furlong'",
     derived("hdr.csv", with_channels("# sensitivity.mid1_v: 100 mV/furlong"))),
    ("header-position", "hdr.csv", "",
     r"hdr\.csv: line \d+: metadata position\.mid1_v: 'link1' is not a position",
     derived("hdr.csv", with_channels("# position.mid1_v: link1"))),
    ("header-unit", "hdr.csv", "",
     r"hdr\.csv: line \d+: metadata unit\.elbow_accel_m_s2: 'furlong' is not one of g",
     derived("hdr.csv", with_channels("# unit.elbow_accel_m_s2: furlong"))),
    ("header-outputs-unknown", "hdr.csv", "",
     r"hdr\.csv: line \d+: output channel 'nosuch': no such column",
     derived("hdr.csv", with_channels("# outputs: tip_accel_m_s2, nosuch"))),
    ("header-and-option-disagree", "hdr.csv",
     "--output tip_accel_m_s2,elbow_accel_m_s2,mid1_v --sensitivity mid1_v=10mV/g",
     r"hdr\.csv: --sensitivity mid1_v=10mV/g disagrees with header sensitivity\.mid1_v: "
     r"100 mV/g",
     derived("hdr.csv", with_channels("# sensitivity.mid1_v: 100 mV/g"))),
]

SIM = "simulate --theta2 0 --duration 10 --seed 1"
REPRO = "reproduce --quick --quiet"
ANY_PROBLEM = r"(read-only|permission|not permitted|cannot write|not writable)"

CASES = [
    # ---- data loss: an output onto an input ------------------------------------------------
    case("identify-csv-over-log", "identify log.csv --csv log.csv", r"log\.csv.*input"),
    case("identify-plot-over-log", "identify log.csv --plot log.csv", r"log\.csv"),
    case("identify-uff-over-log", "identify log.csv --uff log.csv", r"log\.csv.*input"),
    case("identify-csv-over-params", "identify log.csv --params params.toml --csv params.toml",
         r"params\.toml.*input"),
    case("identify-plot-over-log-other-spelling", "identify log.csv --plot ./sub/../log.csv",
         r"log\.csv", folder("sub")),
    case("simulate-out-over-params", f"{SIM} --params params.toml --out params.toml",
         r"params\.toml.*input"),
    case("reproduce-out-over-logs", f"{REPRO} --logs mylogs --out mylogs",
         r"mylogs", logs_folder(("log30.csv", str))),
    # ---- operating-system errors: one line, exit 2 ------------------------------------------
    case("simulate-out-read-only-folder", f"{SIM} --out ro/x.csv", rf"ro/x\.csv.*{ANY_PROBLEM}",
         read_only("ro")),
    case("identify-plot-read-only-folder", "identify log.csv --plot ro/f.png",
         rf"ro/f\.png.*{ANY_PROBLEM}", read_only("ro")),
    case("identify-csv-read-only-folder", "identify log.csv --csv ro/f.csv",
         rf"ro/f\.csv.*{ANY_PROBLEM}", read_only("ro")),
    case("identify-uff-read-only-folder", "identify log.csv --uff ro/f.uff",
         rf"ro/f\.uff.*{ANY_PROBLEM}", read_only("ro")),
    case("reproduce-out-read-only-folder", f"{REPRO} --out ro/res", rf"ro/res.*{ANY_PROBLEM}",
         read_only("ro")),
    case("simulate-out-existing-dir", f"{SIM} --out outdir", r"outdir.*(directory|folder)",
         folder("outdir")),
    case("identify-plot-existing-dir", "identify log.csv --plot outdir.png",
         r"outdir\.png.*(directory|folder)", folder("outdir.png")),
    case("reproduce-out-existing-file", f"{REPRO} --out existing.csv",
         r"existing\.csv.*(not a folder|file|directory)", text_file("existing.csv", "a,b\n")),
    case("simulate-out-under-proc", f"{SIM} --out /proc/x.csv", r"/proc/x\.csv"),
    case("simulate-out-missing-folder", f"{SIM} --out nowhere/deeper/x.csv",
         r"nowhere/deeper.*(no such|does not exist|missing)"),
    case("simulate-out-dev-full", f"{SIM} --out /dev/full", r"/dev/full.*(regular file|device)"),
    case("identify-csv-dev-null", "identify log.csv --csv /dev/null",
         r"/dev/null.*(regular file|device)"),
    case("simulate-out-fifo", f"{SIM} --out pipe.csv", r"pipe\.csv.*(regular file|FIFO|pipe)",
         fifo("pipe.csv")),
    case("simulate-out-empty-name", [*SIM.split(), "--out", ""], r"--out.*empty file name"),
    case("simulate-duration-1e9", "simulate --theta2 0 --duration 1e9 --seed 1 --out x.csv",
         r"x\.csv.*log would take about .*(TiB|GiB).*free", max_seconds=20),
    # ---- silently wrong or empty: now refused by name ---------------------------------------
    case("identify-time-in-ms", "identify log_ms.csv", r"log_ms\.csv.*0\.1 Hz",
         derived("log_ms.csv", lambda m, h, r: ([], ["time", *h[1:]],
                                                [[repr(float(x[0]) * 1000), *x[1:]]
                                                 for x in r]))),
    case("identify-band-above-nyquist", "identify log.csv --band 60:80",
         r"log\.csv.*band 60:80 Hz.*Nyquist.*50 Hz"),
    case("identify-band-without-bins", "identify log.csv --band 1:1.01",
         r"log\.csv.*band 1:1\.01 Hz holds no frequency bin"),
    case("identify-zero-voltage", "identify zero_u.csv", r"zero_u\.csv.*voltage_v.*constant",
         derived("zero_u.csv", constant(1, "0.0"))),
    case("identify-zero-accel", "identify zero_y.csv",
         r"zero_y\.csv.*tip_accel_m_s2.*constant", derived("zero_y.csv", constant(2, "0.0"))),
    case("identify-huge-constant-voltage", "identify big_u.csv",
         r"big_u\.csv.*voltage_v.*(constant|beyond)", derived("big_u.csv", constant(1, "1.7e308"))),
    case("identify-accel-times-1e-160", "identify tiny.csv --format json",
         r"tiny\.csv.*tip_accel_m_s2.*below 1e-100", derived("tiny.csv", scaled(2, 1e-160))),
    case("identify-accel-times-1e154", "identify huge.csv --format json",
         r"huge\.csv.*tip_accel_m_s2.*beyond", derived("huge.csv", scaled(2, 1e154))),
    case("identify-plot-unknown-format", "identify log.csv --plot frf.xyz",
         r"frf\.xyz.*(format|png|pdf|svg)"),
    case("identify-stabilisation-without-lscf", "identify log.csv --stabilisation s.png",
         r"s\.png.*--method lscf"),
    case("identify-stabilisation-unknown-format",
         "identify log.csv --method lscf --stabilisation s.txt", r"s\.txt.*(png|csv)"),
    case("identify-stabilisation-over-log", "identify log.csv --method lscf "
         "--stabilisation log.csv", r"log\.csv.*input"),
    case("identify-orders-reversed", "identify log.csv --method lscf --orders 40:2",
         r"--orders.*LO:HI"),
    case("identify-orders-without-lscf", "identify log.csv --orders 2:20:2",
         r"--orders needs --method lscf"),
    case("identify-no-model-support-without-lscf", "identify log.csv --no-model-support",
         r"--no-model-support needs --method lscf"),
    case("reproduce-out-foreign-folder", f"{REPRO} --out full", r"full.*(not empty|empty)",
         text_file("full/old_report.md", "an earlier run\n")),
    case("reproduce-logs-empty-file", f"{REPRO} --logs mylogs --out res",
         r"mylogs/empty\.csv", logs_folder(("empty.csv", lambda t: ""))),
    case("reproduce-logs-no-angle", f"{REPRO} --logs mylogs --out res",
         r"mylogs/noangle\.csv.*elbow_angle_deg", logs_folder(("noangle.csv", _without_angle))),
    case("reproduce-logs-empty-folder", f"{REPRO} --logs mylogs --out res",
         r"mylogs.*(no .*logs|empty)", logs_folder()),
    case("reproduce-logs-missing", f"{REPRO} --logs nosuch --out res", r"nosuch"),
    # ---- wrong refusals: the old form refused with a hint in the CLI's own syntax -----------
    case("simulate-band-two-numbers",
         "simulate --theta2 0 --duration 10 --seed 1 --band 0 20 --out x.csv",
         r"--band.*LO:HI.*0:20"),
    case("identify-unknown-column-hint", "identify unknown_column.csv",
         r"unknown_column\.csv.*strain_gauge.*--column tip_accel_m_s2=strain_gauge",
         copy_malformed("unknown_column.csv"), forbid=r"columns=\{"),
    case("identify-extra-column-hint", "identify extra.csv",
         r"extra\.csv.*temperature.*--ignore-column",
         derived("extra.csv", lambda m, h, r: (m, [*h, "temperature"], [[*x, "21.5"]
                                                                        for x in r]))),
    case("modes-fem-too-many-modes", "modes --method fem --n-modes 1000 --theta2 0",
         r"--n-modes 1000.*--n-elements", forbid=r"refine n_elements"),
    # ---- found by fuzzing: reader ------------------------------------------------------------
    case("identify-latin1-byte", "identify latin1.csv", r"latin1\.csv.*(line|byte) \d+",
         raw_bytes("latin1.csv", lambda d: _after_first_row(d, b"# \xb0C\n"))),
    case("identify-latin1-in-cell", "identify latin1cell.csv",
         r"latin1cell\.csv.*(line|byte) \d+",
         raw_bytes("latin1cell.csv", lambda d: _replace_cell(d, 5, 1, b"0.5\xb0"))),
    case("identify-latin1-late", "identify latin1late.csv", r"latin1late\.csv.*(line|byte) \d+",
         raw_bytes("latin1late.csv", lambda d: _replace_cell(d, 9000, 2, b"1\xb0"))),
    case("identify-long-field", "identify longfield.csv", r"longfield\.csv.*line \d+",
         raw_bytes("longfield.csv", lambda d: _replace_cell(d, 3, 2, b"1" * 200_000)),
         max_seconds=10),
    case("identify-wide-header", "identify wide.csv", r"wide\.csv", raw_bytes(
        "wide.csv", lambda d: b"time_s,voltage_v,tip_accel_m_s2,"
        + b",".join(b"c%d" % i for i in range(100_000)) + b"\n0,0,0\n0.01,0,0\n"),
        max_seconds=10),
    case("identify-wide-duplicate-header", "identify widedup.csv", r"widedup\.csv", raw_bytes(
        "widedup.csv", lambda d: b"time_s,voltage_v,tip_accel_m_s2,"
        + b",".join([b"x"] * 100_000) + b"\n0,0,0\n"), max_seconds=10),
    case("identify-unicode-digits", "identify udigits.csv", r"udigits\.csv.*line \d+",
         raw_bytes("udigits.csv",
                   lambda d: _replace_cell(d, 4, 1, "\u0661\u0662".encode())),
         forbid=r"report this"),
    case("identify-unicode-space", "identify uspace.csv", r"uspace\.csv.*line \d+",
         raw_bytes("uspace.csv", lambda d: _replace_cell(d, 4, 1, "\u00a00.5".encode())),
         forbid=r"report this"),
    case("identify-nul-byte", "identify nul.csv", r"nul\.csv.*line \d+",
         raw_bytes("nul.csv", lambda d: _replace_cell(d, 2, 2, b"0.1\x00"))),
    case("identify-truncated-row", "identify trunc.csv", r"trunc\.csv.*line \d+",
         raw_bytes("trunc.csv", lambda d: _replace_cell(d, 7, 2, b"")[:-3])),
    case("identify-sample-rate-1e308", "identify fast.csv", r"fast\.csv.*sample_rate_hz",
         derived("fast.csv", lambda m, h, r: (["# sample_rate_hz: 1e308"], h[1:],
                                              [x[1:] for x in r]))),
    case("identify-resolution-5e-324", "identify log.csv --resolution 5e-324",
         r"log\.csv.*resolution 5e-324 Hz.*segments"),
    case("identify-resolution-too-fine", "identify log.csv --resolution 0.001",
         r"resolution"),
    # ---- found by fuzzing: parameters and options ------------------------------------------
    case("modes-params-400-digits", "modes --params big.toml", r"big\.toml.*link1\.length",
         text_file("big.toml", "[link1]\nlength = " + "9" * 400 + "\n")),
    case("modes-params-denormal-length", "modes --params tiny.toml",
         r"tiny\.toml.*link1\.length", text_file("tiny.toml", "[link1]\nlength = 5e-324\n")),
    case("modes-params-nested", "modes --params nested.toml", r"nested\.toml",
         text_file("nested.toml", "[link1]\nlength = " + "[" * 5000 + "]" * 5000 + "\n")),
    case("model-servo-rate-denormal", "model --theta2 30 --servo-rate 5e-324",
         r"--servo-rate 5e-324.*fastest pole"),
    case("modes-fem-micrometre-link", "modes --method fem --params micro.toml --theta2 0",
         r"micro\.toml.*link1\.length|--n-elements|--method exact",
         text_file("micro.toml", "[link1]\nlength = 1e-6\n[link2]\nlength = 1e-6\n")),
    # ---- our own: commands and options -----------------------------------------------------
    case("no-command", "", r"COMMAND|required"),
    case("unknown-command", "frobnicate", r"invalid choice: 'frobnicate'"),
    case("misspelt-option", "modes --thetta2 30", r"unrecognized arguments: --thetta2"),
    case("modes-angle-nan", "modes --theta2 nan", r"--theta2: 'nan'.*finite"),
    case("modes-angle-inf-range", "modes --theta2 0:1e400:1", r"--theta2.*finite"),
    case("modes-angle-range-too-long", "modes --theta2 0:90:1e-9", r"--theta2.*more than"),
    case("modes-angle-range-backwards", "modes --theta2 90:0:15", r"--theta2.*stop >= start"),
    case("modes-kp-inf", "modes --kp inf", r"--kp: 'inf'"),
    case("modes-params-missing", "modes --params nope.toml", r"nope\.toml: no such file"),
    case("modes-params-is-folder", "modes --params pdir", r"pdir", folder("pdir")),
    case("modes-params-bad-toml", "modes --params bad.toml", r"bad\.toml.*line \d+",
         text_file("bad.toml", "[link1\nlength = 0.5\n")),
    case("modes-params-unknown-key", "modes --params unknown.toml",
         r"unknown\.toml.*(link3|unknown)", text_file("unknown.toml", "[link3]\nlength = 1\n")),
    case("modes-mesh-without-fem", "modes --n-elements 8", r"--n-elements 8.*--method fem"),
    case("model-servo-rate-below-nyquist", "model --theta2 30 --servo-rate 10",
         r"--servo-rate 10.*at least \d"),
    case("model-angle-list", "model --theta2 0,30", r"--theta2: '0,30'"),
    case("model-zero-modes", "model --theta2 0 --n-modes 0", r"--n-modes: '0'"),
    case("model-kp2-negative", "model --theta2 0 --kp2 -1", r"--kp2: '-1'"),
    case("model-kp2-inf", "model --theta2 0 --kp2 inf", r"--kp2: 'inf'"),
    case("model-kp2-one-mode", "model --theta2 0 --kp2 43.9 --n-modes 1",
         r"--n-modes 1.*--kp2.*rigid-body"),
    case("model-kp2-absurd", "model --theta2 0 --kp2 1e300", r"--kp2: '1e300'.*<= 1e\+06"),
    case("simulate-rate-not-divisor", "simulate --theta2 0 --duration 1 --seed 1 --sample-rate 300 "
         "--out x.csv", r"(--sample-rate|--internal-rate|300)"),
    case("simulate-negative-seed", "simulate --theta2 0 --duration 1 --seed -2 --out x.csv",
         r"--seed.*-2"),
    case("simulate-zero-duration", "simulate --theta2 0 --duration 0 --seed 1 --out x.csv",
         r"--duration: '0'"),
    case("simulate-negative-duration", "simulate --theta2 0 --duration -5 --seed 1 --out x.csv",
         r"--duration: '-5'"),
    case("simulate-band-backwards", f"{SIM} --band 20:0 --out x.csv", r"--band.*'20:0'"),
    case("simulate-band-negative", f"{SIM} --band -5:20 --out x.csv", r"--band.*'-5:20'"),
    # ---- simulate with both joint servos (issue 12) ------------------------------------------
    case("simulate-excite-elbow-without-kp2", f"{SIM} --excite elbow --out x.csv",
         r"--excite elbow needs --kp2"),
    case("simulate-excite-both-without-kp2", f"{SIM} --excite both --out x.csv",
         r"--excite both needs --kp2"),
    case("simulate-excite-unknown", f"{SIM} --kp2 43.9 --excite wrist --out x.csv",
         r"--excite.*'wrist'.*shoulder.*elbow.*both"),
    case("simulate-kp2-negative", f"{SIM} --kp2 -1 --excite both --out x.csv",
         r"--kp2: '-1'"),
    case("simulate-kp2-inf", f"{SIM} --kp2 inf --out x.csv", r"--kp2: 'inf'"),
    case("simulate-kp2-one-mode", f"{SIM} --kp2 43.9 --n-modes 1 --out x.csv",
         r"--n-modes 1.*--kp2.*rigid-body"),
    case("simulate-kp2-absurd", f"{SIM} --kp2 1e300 --excite both --out x.csv",
         r"--kp2: '1e300'.*<= 1e\+06"),
    case("identify-missing-log", "identify nope.csv", r"nope\.csv.*(no such|not found)"),
    case("identify-log-is-folder", "identify adir", r"adir", folder("adir")),
    case("identify-band-backwards", "identify log.csv --band 20:10", r"--band.*'20:10'"),
    case("identify-window-unknown", "identify log.csv --window nosuch", r"window.*'nosuch'"),
    case("identify-column-unknown-target", "identify log.csv --column bogus=x", r"--column"),
    case("identify-separator-two-chars", "identify log.csv --separator ab", r"--separator"),
    case("identify-zero-peaks", "identify log.csv --n-peaks 0", r"--n-peaks: '0'"),
    *(case(f"identify-malformed-{name.removesuffix('.csv').replace('_', '-')}",
           f"identify {name}", rf"{re.escape(name)}", copy_malformed(name))
      for name in ("empty.csv", "header_only.csv", "duplicate_column.csv",
                   "ragged_row_short.csv", "non_numeric_cell.csv", "non_monotonic_time.csv",
                   "no_time_no_rate.csv", "negative_sample_rate.csv", "bad_accel_unit.csv",
                   "conflicting_sample_rate.csv", "too_few_samples.csv")),
    case("reproduce-negative-seed", f"{REPRO} --seed -1 --out res", r"seed.*-1"),
    # ---- calibrate (issue 13) ----------------------------------------------------------------
    case("calibrate-unknown-parameter", "calibrate f.csv --free EI1,EI3",
         r"--free.*'EI3'.*unknown.*short names are .*EI1.*tip_mass2",
         text_file("f.csv", CAL_CSV)),
    case("calibrate-too-few-frequencies", "calibrate log.csv --quiet",
         r"\d frequencies for 3 free parameter.*EI1, EI2, tip_mass2.*more frequencies than"),
    case("calibrate-unidentifiable", "calibrate f.csv --free EI1,hub_inertia2",
         r"not identifiable: the frequencies do not depend on hub_inertia2.*fix it",
         text_file("f.csv", CAL_CSV)),
    case("calibrate-unphysical", "calibrate far.csv --free hub_offset2 --quiet",
         r"hub_offset2 ran to a factor 20 from its start value.*physically",
         text_file("far.csv", CAL_CSV_FAR)),
    case("calibrate-not-logs-or-table", "calibrate notes.txt",
         r"notes\.txt: neither a frequency table.*nor a log",
         text_file("notes.txt", "the rig was tested on Monday\n")),
    case("calibrate-log-without-angle", "calibrate noangle.csv",
         r"noangle\.csv.*elbow_angle_deg", derived(
             "noangle.csv", lambda m, h, r: ([x for x in m if "elbow_angle_deg" not in x], h, r))),
    case("calibrate-table-bad-cell", "calibrate bad.csv",
         r"bad\.csv:3: column frequency_hz: 'fast'",
         text_file("bad.csv", CAL_CSV.replace("0.9251", "fast"))),
    case("calibrate-table-missing-column", "calibrate nosigma.csv",
         r"nosigma\.csv:1: missing column\(s\) frequency_std_hz",
         text_file("nosigma.csv", "theta2_deg,kp_v_per_rad,mode,frequency_hz\n0,,1,0.18\n")),
    case("calibrate-empty-folder", "calibrate mylogs", r"mylogs.*no .*logs", logs_folder()),
    case("calibrate-missing-input", "calibrate nope.csv", r"nope\.csv.*(no such|not found)"),
    case("calibrate-out-is-file", "calibrate f.csv --out existing.csv",
         r"existing\.csv.*not a folder", text_file("f.csv", CAL_CSV),
         text_file("existing.csv", "a,b\n")),
    case("calibrate-out-over-params", "calibrate f.csv --params cal/calibrated.toml --out cal",
         r"cal/calibrated\.toml.*input", text_file("f.csv", CAL_CSV),
         text_file("cal/calibrated.toml", PARAMS)),
    case("calibrate-free-empty", ["calibrate", "f.csv", "--free", ","], r"--free.*expected",
         text_file("f.csv", CAL_CSV)),
    # ---- several records, impact tests, exports (issue 10) -------------------------------
    case("identify-records-sample-rate-differs", "identify log.csv slow.csv",
         r"slow\.csv: not the configuration of log\.csv: sample rate 50 Hz, log\.csv 100 Hz",
         derived("slow.csv", lambda meta, header, rows: scaled(0, 2.0)(
             [m for m in meta if "sample_rate" not in m], header, rows))),
    case("identify-records-elbow-angle-differs", "identify log.csv other.csv",
         r"other\.csv: not the configuration of log\.csv: header elbow angle 45",
         derived("other.csv", lambda meta, header, rows: (
             [("# elbow_angle_deg: 45" if m.startswith("# elbow_angle_deg") else m)
              for m in meta], header, rows))),
    case("identify-records-channels-differ", "identify log.csv g.csv",
         r"g\.csv: not the configuration of log\.csv: channels voltage_v -> accel_g",
         derived("g.csv", lambda meta, header, rows: (
             meta, [("accel_g" if h == "tip_accel_m_s2" else h) for h in header], rows))),
    case("identify-record-given-twice", "identify log.csv ./log.csv",
         r"log\.csv: record given twice"),
    case("identify-empty-folder", "identify empty", r"empty: folder holds no measurement",
         folder("empty")),
    case("identify-pre-trigger-without-trigger", "identify log.csv --pre-trigger 10",
         r"--pre-trigger 10: applies with --trigger"),
    case("identify-pre-trigger-negative", "identify log.csv --pre-trigger -3",
         r"--pre-trigger.*-3.*whole number >= 0"),
    case("identify-trigger-zero", "identify log.csv --trigger 0",
         r"--trigger.*'0'.*other than 0"),
    case("identify-trigger-nan", "identify log.csv --trigger nan", r"--trigger.*'nan'"),
    case("identify-trigger-never-reached", "identify log.csv --trigger 1e6",
         r"log\.csv: no complete hit at --trigger 1e\+06"),
    case("identify-strict-noise-is-no-hammer-record",
         "identify log.csv --window force --strict", r"log\.csv: double hit"),
    case("identify-xscale-unknown", "identify log.csv --plot f.png --xscale dB",
         r"--xscale.*'dB'"),
    case("identify-frf-csv-over-log", "identify log.csv --frf-csv log.csv",
         r"log\.csv.*input"),
    case("identify-shapes-csv-over-log", "identify log.csv --shapes-csv log.csv",
         r"log\.csv.*input"),
    case("identify-unknown-format", "identify log.xyz", r"log\.xyz: unknown measurement format",
         text_file("log.xyz", "1,2,3\n")),
    # ---- several response channels (issue 10) ---------------------------------------------
    *(case(f"identify-channels-{id}", f"identify {file} {argv}", pattern,
           derived("multi.csv", with_channels()), *extra)
      for id, file, argv, pattern, *extra in CHANNEL_CASES),
]

#: Cases run a second time through a real ``python -m flexarm`` subprocess.
REAL = {"identify-latin1-late", "simulate-out-dev-full", "simulate-duration-1e9"}


@pytest.fixture
def case_folder(tmp_path, base_log):
    work = tmp_path / "case"
    work.mkdir()
    shutil.copy(base_log, work / "log.csv")
    (work / "params.toml").write_text(PARAMS)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    yield work, scratch
    release(work)


def check_refusal(c: Case, run: Run, before: dict, after: dict) -> None:
    lines = run.stderr.strip().splitlines()
    assert "Traceback" not in run.stderr + run.stdout, run.stderr[-3000:]
    assert run.status == 2, f"exit {run.status}; stderr: {run.stderr[-2000:]}"
    assert len(lines) == 1, f"{len(lines)} lines on stderr: {run.stderr[-2000:]}"
    assert re.match(r"flexarm( [a-z]+)?: error: ", lines[0]), lines[0]
    assert re.search(c.pattern, lines[0], re.I), f"{c.pattern!r} not in {lines[0]!r}"
    if c.forbid:
        assert not re.search(c.forbid, lines[0]), lines[0]
    assert after == before, _difference(before, after)
    if c.max_seconds is not None:
        assert run.seconds < c.max_seconds, f"refused after {run.seconds:.1f} s"


def _difference(before: dict, after: dict) -> str:
    new = sorted(set(after) - set(before))
    gone = sorted(set(before) - set(after))
    changed = sorted(k for k in set(before) & set(after) if before[k] != after[k])
    return f"new: {new}, removed: {gone}, changed: {changed}"


def test_harness_sees_tracebacks_exit_codes_and_hidden_files(tmp_path):
    # the checks must be able to fail: an uncaught exception, a hidden temporary left behind
    folder, scratch = tmp_path / "f", tmp_path / "s"
    folder.mkdir()
    scratch.mkdir()
    before = snapshot(folder)

    def crash() -> None:
        Path(".x.csv.tmp").write_text("half")
        raise ZeroDivisionError("boom")

    run = run_forked([], folder, scratch, target=crash)
    assert run.status == 1 and "Traceback" in run.stderr and "ZeroDivisionError" in run.stderr
    assert _difference(before, snapshot(folder)) == "new: ['.x.csv.tmp'], removed: [], changed: []"
    run = run_forked([], folder, scratch, target=lambda: sys.exit(2))
    assert run.status == 2
    run = run_forked([], folder, scratch, target=lambda: np.log(np.zeros(1)))
    assert "RuntimeWarning: divide by zero" in run.stderr  # a leaked warning is seen


def test_corpus_is_large_and_ids_unique():
    ids = [c.id for c in CASES]
    assert len(ids) >= 60 and len(set(ids)) == len(ids)
    assert REAL <= set(ids)


@pytest.mark.parametrize("c", CASES, ids=[c.id for c in CASES])
def test_misuse_is_refused_in_one_line(c: Case, case_folder):
    work, scratch = case_folder
    for prepare in c.prepare:
        prepare(work)
    before = snapshot(work)
    run = run_forked(list(c.argv), work, scratch)
    check_refusal(c, run, before, snapshot(work))


@pytest.mark.parametrize("c", [c for c in CASES if c.id in REAL],
                         ids=[c.id for c in CASES if c.id in REAL])
def test_misuse_in_a_fresh_interpreter(c: Case, case_folder):
    work, _ = case_folder
    for prepare in c.prepare:
        prepare(work)
    before = snapshot(work)
    check_refusal(c, run_subprocess(list(c.argv), work), before, snapshot(work))


# --------------------------------------------------------------------------------------------
# Misuse that must be accepted: exit 0, valid JSON, inputs untouched


def strict_json(text: str):
    """json.loads that refuses NaN and Infinity (Python's json accepts them by default)."""

    def refuse(token: str):
        raise ValueError(f"{token} is not JSON")

    return json.loads(text, parse_constant=refuse)


@dataclasses.dataclass(frozen=True)
class Accepted:
    id: str
    argv: tuple[str, ...]
    prepare: tuple[Callable[[Path], None], ...] = ()
    stderr: str | None = None  # what stderr must say (an assumption, a note)
    check: Callable[[Run, Path], None] | None = None
    outputs: tuple[str, ...] = ()  # files the command may create


def accepted(id, argv, *prepare, stderr=None, check=None, outputs=()) -> Accepted:
    return Accepted(id, tuple(argv.split()), tuple(prepare), stderr, check, tuple(outputs))


def _channels_json(run: Run, _folder: Path) -> None:
    """Three channels accepted: mid1_v read in V through its sensitivity (its name states V),
    the shapes reported, no MAC without positions (said in a note)."""
    payload = strict_json(run.stdout)
    channels = {c["name"]: c for c in payload["channels"]}
    assert channels["mid1_v"]["read_as"] == "in V, as its name states, divided by 100mV/g"
    assert payload["mode_shapes"]["n_outputs"] == 3
    assert any("no MAC against the model: no position" in n for n in payload["notes"])


def _angles(expected):
    def check(run: Run, _folder: Path) -> None:
        assert strict_json(run.stdout)["theta2_deg"] == expected
    return check


def _magic(name: str, magic: bytes):
    def check(_run: Run, base: Path) -> None:
        assert (base / name).read_bytes().startswith(magic), (base / name).read_bytes()[:8]
    return check


def _header_angle(_run: Run, base: Path) -> None:
    header = (base / "x.csv").read_text().split("\n", 1)[0]
    assert header == "# elbow_angle_deg: 30", header


def _notes_in_table(pattern: str):
    def check(run: Run, _base: Path) -> None:
        assert re.search(rf"^note: .*{pattern}", run.stdout, re.M), run.stdout
    return check



def _same_fit_as_unscaled(reference: dict):
    def check(run: Run, _base: Path) -> None:
        out = strict_json(run.stdout)
        got = [f["frequency_hz"] for f in out["fit"]]
        # the fit normalises each channel inside: frequencies to 1e-9 relative (issue 8)
        np.testing.assert_allclose(got, reference["fit"], rtol=1e-9)
    return check


def _has_notes(run: Run, _base: Path) -> None:
    # 60 s at 30 deg: 4 segments at 0.049 Hz; the model's mode 1 (0.18 Hz) cannot be found
    assert strict_json(run.stdout).get("notes"), "a short record must say what it missed"


def _g_log(meta, header, rows):
    return [], [header[0], header[1], "accel"], [[r[0], r[1], repr(float(r[2]) / 9.80665)]
                                               for r in rows]


ACCEPTED = [
    accepted("modes-negative-range", "modes --theta2 -30:30:15 --format json",
             check=_angles([-30.0, -15.0, 0.0, 15.0, 30.0])),
    accepted("modes-negative-list", "modes --theta2 -30,0 --format json",
             check=_angles([-30.0, 0.0])),
    accepted("modes-range-rounded", "modes --theta2 0.1:0.3:0.1 --format json",
             check=_angles([0.1, 0.2, 0.3])),
    accepted("model-negative-angle", "model --theta2 -30 --format json"),
    accepted("simulate-header-angle-rounded",
             "simulate --theta2 30 --duration 5 --seed 1 --out x.csv",
             check=_header_angle, outputs=("x.csv",)),
    accepted("simulate-band-lo-hi", "simulate --theta2 0 --duration 5 --seed 1 --band 0:20 "
             "--out x.csv", outputs=("x.csv",)),
    accepted("simulate-two-inputs", "simulate --theta2 30 --duration 5 --seed 1 --kp 8.7 "
             "--kp2 43.9 --excite both --n-modes 4 --out x.csv", outputs=("x.csv",)),
    accepted("simulate-format-json", "simulate --theta2 0 --duration 5 --seed 1 --out x.csv "
             "--format json", check=lambda run, _b: strict_json(run.stdout),
             outputs=("x.csv",)),
    accepted("identify-plot-pdf", "identify log.csv --plot f.pdf",
             check=_magic("f.pdf", b"%PDF"), outputs=("f.pdf",)),
    accepted("identify-plot-svg", "identify log.csv --plot f.svg",
             check=_magic("f.svg", b"<?xml"), outputs=("f.svg",)),
    accepted("identify-ignore-column", "identify extra.csv --ignore-column temperature",
             derived("extra.csv", lambda m, h, r: (m, [*h, "temperature"],
                                                   [[*x, "21.5"] for x in r]))),
    accepted("identify-accel-without-unit", "identify glog.csv --theta2 30",
             derived("glog.csv", _g_log), stderr=r"accel.*(assum|m/s)"),
    accepted("identify-channels-volts-assumed", f"identify multi.csv {THREE} --format json",
             derived("multi.csv", with_channels()), check=_channels_json),
    accepted("identify-n-peaks-more-than-found", "identify log.csv --n-peaks 12",
             check=_notes_in_table(r"found \d+ of 12")),
    accepted("identify-short-record-notes", "identify short.csv --format json",
             derived("short.csv", lambda m, h, r: (m, h, r[:6000])),
             check=_has_notes),
]


@pytest.mark.parametrize("a", ACCEPTED, ids=[a.id for a in ACCEPTED])
def test_misuse_that_must_be_accepted(a: Accepted, case_folder):
    work, scratch = case_folder
    for prepare in a.prepare:
        prepare(work)
    before = snapshot(work)
    run = run_forked(list(a.argv), work, scratch)
    assert "Traceback" not in run.stderr + run.stdout, run.stderr[-3000:]
    assert run.status == 0, run.stderr[-2000:]
    if a.stderr:
        assert re.search(a.stderr, run.stderr), run.stderr[-2000:]
    assert "Warning" not in run.stderr, run.stderr[-2000:]  # no leaked numpy warnings
    if "--format json" in " ".join(a.argv):
        strict_json(run.stdout)
    after = snapshot(work)
    for name in a.outputs:
        assert after.pop(name, ("missing",))[0] == "file", f"{name} not written"
    assert after == before, _difference(before, after)
    if a.check:
        a.check(run, work)


def test_fit_does_not_depend_on_the_acceleration_scale(case_folder):
    # the same log with the acceleration x1e-8: the fit must not stay at its starting values
    work, scratch = case_folder
    derived("small.csv", scaled(2, 1e-8))(work)
    reference = strict_json(run_forked(["identify", "log.csv", "--format", "json"], work,
                                       scratch).stdout)
    run = run_forked(["identify", "small.csv", "--format", "json"], work, scratch)
    assert run.status == 0, run.stderr
    _same_fit_as_unscaled({"fit": [f["frequency_hz"] for f in reference["fit"]]})(run, work)


def test_help_points_to_a_document_in_the_repository(case_folder):
    work, scratch = case_folder
    for command in ("simulate", "identify"):
        run = run_forked([command, "--help"], work, scratch)
        assert run.status == 0
        assert "MODEL.md" not in run.stdout, f"{command} --help names MODEL.md"
        for doc in re.findall(r"docs/[\w.-]+\.md", run.stdout):
            assert (REPO / doc).is_file(), f"{command} --help points to missing {doc}"
    for command in ("modes", "model", "simulate", "identify", "reproduce"):
        text = run_forked([command, "--help"], work, scratch).stdout
        assert not re.search(r"``|:func:|:mod:|:class:|:math:", text), command


# --------------------------------------------------------------------------------------------
# Signals: a run that is stopped leaves nothing behind


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_signal_during_simulate_leaves_no_temporary(case_folder, signum):
    work, _ = case_folder
    before = snapshot(work)
    proc = subprocess.Popen([sys.executable, "-m", "flexarm", "simulate", "--theta2", "30",
                             "--duration", "36000", "--seed", "1", "--out", "big.csv"],
                            cwd=work, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_limit_memory)
    deadline = time.monotonic() + 4.0
    # wait until the run is writing (a new entry in the folder) or has surely started
    while time.monotonic() < deadline and snapshot(work).keys() == before.keys():
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode != 0, "a stopped run must not report success"
    assert "Traceback" not in stderr, stderr[-2000:]
    assert snapshot(work) == before, _difference(before, snapshot(work))


def test_concurrent_reproduce_into_one_folder_is_refused(case_folder):
    # two runs into one --out would mix their results; the second is refused by name while
    # the first holds the folder (issue 8: a lock on --out), and the first still succeeds
    work, _ = case_folder
    argv = [sys.executable, "-m", "flexarm", "reproduce", "--quick", "--quiet", "--out", "res"]
    first = subprocess.Popen(argv, cwd=work, env=_env(), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, preexec_fn=_limit_memory)
    try:
        deadline = time.monotonic() + 10.0
        names = set(snapshot(work))
        while time.monotonic() < deadline and set(snapshot(work)) == names:
            time.sleep(0.05)  # until the first run has claimed something in the folder
        assert first.poll() is None, "the first run ended before the second could start"
        second = run_subprocess(["reproduce", "--quick", "--quiet", "--out", "res"], work)
    finally:
        _, err = first.communicate(timeout=120)
    lines = second.stderr.strip().splitlines()
    assert second.status == 2 and len(lines) == 1, second.stderr[-2000:]
    assert re.search(r"res.*(lock|another|in use|running)", lines[0], re.I), lines[0]
    assert first.returncode == 0, err[-2000:]
    assert "Traceback" not in err + second.stderr
