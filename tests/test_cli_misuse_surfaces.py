"""A held-out misuse corpus of the surfaces added after the first one: several records and
channels, TDMS/.mat/HDF5, two inputs, lscf, calibrate, plan, parameter files, links, locks.

It is judged as the first corpus (``test_cli_misuse.py``, whose harness it uses): each case
runs ``python -m flexarm ...`` forked in a folder of its own and must exit with status 2,
print exactly one line ``flexarm CMD: error: ...`` that says what the case's pattern says, no
traceback, and leave every file of the folder byte-identical with no new file (hidden
temporaries and lock files included). The classes:

* outputs lost or left half-written: an existing output replaced, a user's file in an output
  folder, an output folder that is or lies inside an input, two outputs that are one file, a
  refusal on a later output after the first ones were written, a locked folder;
* hangs and tracebacks: FIFOs and devices as inputs, a scheduler that never answers or a
  malformed address, unbounded sizes and absurd gains;
* silent wrong answers: a stale TDMS index, the same record twice, a channel that overflows
  after its sensitivity, NaN metadata, v1 = v2, a header that contradicts the record, records
  of different channels or inputs averaged (either order), a test level of 5, a frequency
  table given twice;
* messages: progress or library warnings before the refusal.

A second group must succeed: unusual but legitimate input (a spreadsheet's frequency table
with a byte-order mark and CRLF, extra columns, an npTDMS-written record beside the stale
index of another recording, --overwrite).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_cli_misuse import (
    CAL_CSV,
    Case,
    _difference,
    _env,
    _split,
    base_log,  # noqa: F401 - the session log fixture
    case,
    case_folder,  # noqa: F401 - the folder fixture
    check_refusal,
    derived,
    fifo,
    run_forked,
    snapshot,
    strict_json,
    text_file,
    with_channels,
)

SIM = "simulate --theta2 0 --duration 10 --seed 1"
THREE = "--output tip_accel_m_s2,elbow_accel_m_s2,mid1_v --sensitivity mid1_v=100mV/g"
OUTPUTS_LINE = "# outputs: tip_accel_m_s2, elbow_accel_m_s2, mid1_v"


# --------------------------------------------------------------------------------------------
# Inputs made from the session log (100 Hz, 30 deg, 12 000 samples)

def _columns(folder: Path) -> tuple[dict, dict[str, np.ndarray]]:
    meta, header, rows = _split((folder / "log.csv").read_text())
    data = np.array(rows, dtype=float)
    metadata = {m[1:].split(":", 1)[0].strip(): m.split(":", 1)[1].strip() for m in meta}
    return metadata, {name: data[:, k] for k, name in enumerate(header)}


def tdms(name: str, *, rate_hz: float = 100.0, angle: float = 30.0, index: bool = False):
    """The session log as an NI TDMS file written by npTDMS (voltage_v, tip_accel_m_s2 with
    wf_increment; the angle a file property)."""
    def prepare(folder: Path) -> None:
        from nptdms import ChannelObject, RootObject, TdmsWriter

        _, columns = _columns(folder)
        step = {"wf_increment": 1.0 / rate_hz}
        with TdmsWriter(str(folder / name), index_file=index) as writer:
            writer.write_segment([
                RootObject(properties={"elbow_angle_deg": angle}),
                ChannelObject("rig", "voltage_v", columns["voltage_v"], properties=step),
                ChannelObject("rig", "tip_accel_m_s2", columns["tip_accel_m_s2"],
                              properties=step)])
    return prepare


def stale_index(name: str):
    """``name``.tdms_index of another recording (50 Hz, 0 deg), left beside ``name``."""
    def prepare(folder: Path) -> None:
        tdms("other.tdms", rate_hz=50.0, angle=0.0, index=True)(folder)
        os.replace(folder / "other.tdms_index", folder / f"{name}_index")
        (folder / "other.tdms").unlink()
    return prepare


def truncated(source: str, name: str, keep: float = 0.6):
    def prepare(folder: Path) -> None:
        data = (folder / source).read_bytes()
        (folder / name).write_bytes(data[:int(len(data) * keep)])
    return prepare


def hdf5_nan_rate(name: str):
    def prepare(folder: Path) -> None:
        import h5py

        _, columns = _columns(folder)
        with h5py.File(folder / name, "w") as handle:
            handle.attrs["sample_rate_hz"] = math.nan
            handle.attrs["elbow_angle_deg"] = 30.0
            handle["voltage_v"] = columns["voltage_v"]
            handle["tip_accel_m_s2"] = columns["tip_accel_m_s2"]
    return prepare


def mat_nan_angle(name: str):
    def prepare(folder: Path) -> None:
        import scipy.io

        _, columns = _columns(folder)
        scipy.io.savemat(folder / name, {"time_s": columns["time_s"],
                                         "voltage_v": columns["voltage_v"],
                                         "tip_accel_m_s2": columns["tip_accel_m_s2"],
                                         "elbow_angle_deg": math.nan})
    return prepare


def two_inputs(name: str, second: str, *header: str):
    """The session log with a voltage2_v column: ``same`` (v1 again) or ``zero``."""
    def change(meta, head, rows):
        cells = [(r[1] if second == "same" else "0.0") for r in rows]
        return ([*meta, *header], [*head[:2], "voltage2_v", *head[2:]],
                [[*r[:2], c, *r[2:]] for r, c in zip(rows, cells, strict=True)])
    return derived(name, change)


def copy(source: str, name: str):
    return lambda folder: shutil.copy(folder / source, folder / name)


def hard_link(source: str, name: str):
    return lambda folder: os.link(folder / source, folder / name)


def symlink(source: str, name: str):
    return lambda folder: os.symlink(source, folder / name)


def logs_folder(name: str, *files: str):
    """Folder ``name`` holding copies of the session log under ``files``."""
    def prepare(folder: Path) -> None:
        (folder / name).mkdir()
        for file in files:
            shutil.copy(folder / "log.csv", folder / name / file)
    return prepare


def earlier_reproduce(name: str, *extra: str):
    """The folder of an earlier ``reproduce`` (its marker lists report.md), plus files the
    user added to it since."""
    def prepare(folder: Path) -> None:
        import json

        from flexarm.experiments.reproduce import MARKER

        (folder / name).mkdir()
        (folder / name / "report.md").write_text("# report\n")
        (folder / name / MARKER).write_text(json.dumps({"tool": "flexarm reproduce",
                                                        "files": ["report.md"]}))
        for file in extra:
            (folder / name / file).write_text("the user's own\n")
    return prepare


def overflowing_mid(meta, header, rows):
    """multi.csv with mid1_v near 1e99 V: within the reader's bound of 1e100, beyond it once
    divided by 100 mV/g (x 98 m/s^2 per V)."""
    meta, header, rows = with_channels()(meta, header, rows)
    return meta, header, [[*r[:-1], repr(float(r[-1]) * 1e99 / 0.05)] for r in rows]


TABLE_TWICE = "theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\n"


def table_row(mode: str = "1", frequency: str = "0.1792", sigma: str = "0.0002") -> str:
    return (CAL_CSV.replace("0,,1,0.1792,0.0002", f"0,,{mode},{frequency},{sigma}"))


# --------------------------------------------------------------------------------------------
# The corpus of refusals

PARAMS_FIFO_COMMANDS = {
    "modes": "modes --theta2 0",
    "model": "model --theta2 0",
    "simulate": f"{SIM} --out x.csv",
    "identify": "identify log.csv",
    "calibrate": "calibrate cal.csv",
    "plan": "plan --theta2 0 --durations 60 --seeds 1 --out pl",
    "reproduce": "reproduce --quick --quiet --out res",
}

CASES: list[Case] = [
    # ---- outputs lost or left half-written --------------------------------------------------
    case("simulate-replaces-an-existing-log", f"{SIM} --out log.csv",
         r"log\.csv: exists; refusing to replace it.*--overwrite"),
    case("calibrate-replaces-a-users-table", "calibrate cal.csv --out cal",
         r"cal/parameters\.csv: exists.*--overwrite", text_file("cal.csv", CAL_CSV),
         text_file("cal/parameters.csv", "mine\n")),
    case("plan-replaces-a-users-summary", "plan --theta2 0 --durations 60 --seeds 1 --out pl",
         r"pl/summary\.csv: exists.*--overwrite", text_file("pl/summary.csv", "mine\n"),
         max_seconds=10),
    case("reproduce-would-delete-a-users-file",
         "reproduce --quick --quiet --out res --overwrite",
         r"res: holds res/notes\.txt, which the earlier run did not write",
         earlier_reproduce("res", "notes.txt")),
    case("reproduce-replaces-an-earlier-run-unasked", "reproduce --quick --quiet --out res",
         r"res: holds the output of an earlier run; pass --overwrite", earlier_reproduce("res")),
    case("calibrate-out-is-the-input-folder", "calibrate rig_logs --out rig_logs",
         r"rig_logs: --out is an input of this run", logs_folder("rig_logs", "a.csv")),
    case("calibrate-out-inside-the-input-folder", "calibrate rig_logs --out rig_logs/cal",
         r"rig_logs/cal: --out lies inside the input folder .*rig_logs",
         logs_folder("rig_logs", "a.csv")),
    case("identify-output-inside-the-input-folder", "identify rig_logs --csv rig_logs/fit.csv",
         r"rig_logs/fit\.csv: --csv lies inside the input folder",
         logs_folder("rig_logs", "a.csv")),
    case("reproduce-out-inside-logs", "reproduce --quick --quiet --logs rig_logs "
         "--out rig_logs/res", r"rig_logs/res: --out lies inside the input folder",
         logs_folder("rig_logs", "a.csv")),
    case("identify-two-outputs-one-file", "identify log.csv --csv out.csv --frf-csv out.csv",
         r"out\.csv: given as --csv and as --frf-csv; two outputs of one run"),
    case("identify-two-outputs-one-file-by-link", "identify log.csv --csv out.csv "
         "--frf-csv again.csv --overwrite", r"again\.csv: given as --csv and as --frf-csv",
         text_file("out.csv", "mine\n"), hard_link("out.csv", "again.csv")),
    case("identify-later-output-is-an-input-by-hard-link",
         "identify log.csv --csv a.csv --frf-csv same.csv",
         r"same\.csv: is the same file as an input", hard_link("log.csv", "same.csv")),
    case("identify-later-output-is-an-input-by-symlink",
         "identify log.csv --csv a.csv --shapes-csv alias.csv",
         r"alias\.csv: is an input of this run", symlink("log.csv", "alias.csv")),
    case("plan-malformed-scheduler-leaves-no-folder",
         "plan --theta2 0 --durations 60 --seeds 1 --scheduler 10.0.0.5 --out pl",
         r"scheduler '10\.0\.0\.5': expected an address tcp://HOST:PORT"),
    # ---- hangs and tracebacks ---------------------------------------------------------------
    *(case(f"{name}-params-fifo", f"{argv} --params pipe.toml",
           r"pipe\.toml: is a FIFO, not a regular file", fifo("pipe.toml"),
           text_file("cal.csv", CAL_CSV), max_seconds=10)
      for name, argv in PARAMS_FIFO_COMMANDS.items()),
    case("modes-params-dev-zero", "modes --theta2 0 --params /dev/zero",
         r"/dev/zero: is a device, not a regular file", max_seconds=10),
    case("model-params-dev-urandom", "model --theta2 0 --params /dev/urandom",
         r"/dev/urandom: is a device, not a regular file", max_seconds=10),
    case("params-too-large", "modes --theta2 0 --params big.toml",
         r"big\.toml: \d+ bytes, more than the 1048576 bytes",
         text_file("big.toml", "# padding\n" * 200_000)),
    case("identify-fifo-record", "identify pipe.csv", r"pipe\.csv: is a FIFO",
         fifo("pipe.csv"), max_seconds=10),
    case("calibrate-fifo-input-peeked", "calibrate pipe.csv", r"pipe\.csv: is a FIFO",
         fifo("pipe.csv"), max_seconds=10),
    case("calibrate-dev-zero-input", "calibrate /dev/zero", r"/dev/zero: is a device",
         max_seconds=10),
    case("plan-seeds-1e9", "plan --seeds 1000000000 --out pl",
         r"--seeds: '1000000000': expected a whole number from 1 to 10000", max_seconds=10),
    case("plan-too-many-tasks", "plan --theta2 0:90:0.01 --seeds 100 --out pl",
         r"--seeds = 100: \d+ tasks.*at most 100000", max_seconds=10),
    case("plan-refused-duration", "plan --theta2 0 --durations 0.001 --seeds 1 --out pl",
         r"--durations value 1 = 0\.001: .*64 to", max_seconds=10),
    case("model-n-modes-30000", "model --theta2 0 --n-modes 30000",
         r"--n-modes: '30000': expected a whole number from 1 to 100"),
    case("simulate-n-modes-30000", f"{SIM} --n-modes 30000 --out x.csv",
         r"--n-modes: '30000': expected a whole number from 1 to 100"),
    case("modes-n-modes-30000", "modes --theta2 0 --n-modes 30000",
         r"--n-modes: '30000': expected a whole number from 1 to 1000"),
    case("modes-fem-n-elements-1e7", "modes --theta2 0 --method fem --n-elements 10000000",
         r"--n-elements: '10000000': expected a whole number from 1 to 400"),
    case("calibrate-closed-loop-modes-30000", "calibrate cal.csv --closed-loop-modes 30000",
         r"--closed-loop-modes: '30000': expected a whole number from 1 to 100",
         text_file("cal.csv", CAL_CSV)),
    case("calibrate-table-mode-1e6", "calibrate cal.csv",
         r"cal\.csv:\d+: column mode: '1000000' must be a whole number from 1 to 100",
         text_file("cal.csv", table_row(mode="1000000"))),
    case("simulate-kp-1e300", f"{SIM} --kp 1e300 --out x.csv",
         r"--kp: '1e300': expected a number >= 0 V/rad and <= 1e\+06 V/rad"),
    case("simulate-damping-ratio-1e300", f"{SIM} --damping-ratio 1e300 --out x.csv",
         r"--damping-ratio: '1e300': expected a number >= 0 and < 1"),
    case("calibrate-sigma-1e-320", "calibrate cal.csv",
         r"cal\.csv: row 1: frequency_std_hz = .*out of range \(must be >= 1e-09 x frequency_hz\)",
         text_file("cal.csv", table_row(sigma="1e-320"))),
    case("identify-kp-1e308", "identify log.csv --kp 1e308",
         r"--kp: '1e308': expected a number > 0 V/rad and <= 1e\+06 V/rad"),
    # ---- silent wrong answers ---------------------------------------------------------------
    case("identify-record-copied", "identify log.csv copy.csv",
         r"copy\.csv: the same record as log\.csv \(identical content",
         copy("log.csv", "copy.csv")),
    case("identify-record-hard-linked", "identify log.csv link.csv",
         r"link\.csv: the same record as log\.csv", hard_link("log.csv", "link.csv")),
    case("reproduce-logs-with-a-copy", "reproduce --quick --logs mine --out res",
         r"b\.csv: the same record as .*a\.csv \(identical content",
         logs_folder("mine", "a.csv", "b.csv"), max_seconds=10),
    case("identify-record-twice-in-folders", "identify a b",
         r"b/log\.csv: the same record as a/log\.csv", logs_folder("a", "log.csv"),
         logs_folder("b", "log.csv")),
    case("identify-channel-overflows-after-sensitivity", f"identify big.csv {THREE}",
         r"big\.csv: sample \d+, column 'mid1_v \(in SI units after its sensitivity or "
         r"unit\)'.*beyond \+-1e\+100", derived("big.csv", overflowing_mid)),
    case("identify-hdf5-nan-sample-rate", "identify rec.h5",
         r"rec\.h5: root attribute sample_rate_hz = nan: not a finite number",
         hdf5_nan_rate("rec.h5")),
    case("identify-mat-nan-angle", "identify rec.mat",
         r"rec\.mat: variable elbow_angle_deg = nan: not a finite number",
         mat_nan_angle("rec.mat")),
    case("identify-identical-inputs", "identify same.csv",
         r"same\.csv: voltage2_v \(v2\) is identical to voltage_v \(v1\)",
         two_inputs("same.csv", "same", "# kp2_v_per_rad: 43.9", "# excite: both")),
    case("identify-excite-elbow-v2-zero", "identify quiet.csv",
         r"quiet\.csv: header excite: elbow, but voltage2_v \(v2\) is all zero",
         two_inputs("quiet.csv", "zero", "# kp2_v_per_rad: 43.9", "# excite: elbow")),
    case("identify-single-then-multi-channel", "identify log.csv multi.csv",
         r"multi\.csv: not the configuration of log\.csv: response channels",
         derived("multi.csv", with_channels(OUTPUTS_LINE))),
    case("identify-multi-then-single-channel", "identify multi.csv log.csv",
         r"log\.csv: not the configuration of multi\.csv: response channels none of its own",
         derived("multi.csv", with_channels(OUTPUTS_LINE))),
    case("identify-one-then-two-inputs", "identify log.csv two.csv",
         r"two\.csv: not the configuration of log\.csv: two inputs, log\.csv one input",
         two_inputs("two.csv", "zero", "# kp2_v_per_rad: 43.9")),
    case("identify-two-then-one-input", "identify two.csv log.csv",
         r"log\.csv: not the configuration of two\.csv: one input, two\.csv two inputs",
         two_inputs("two.csv", "zero", "# kp2_v_per_rad: 43.9")),
    case("calibrate-alpha-5", "calibrate cal.csv --alpha 5",
         r"--alpha: '5': expected a number > 0 and < 1", text_file("cal.csv", CAL_CSV)),
    case("calibrate-table-given-twice", "calibrate cal.csv again.csv",
         r"again\.csv: the same record as cal\.csv", text_file("cal.csv", CAL_CSV),
         copy("cal.csv", "again.csv")),
    case("calibrate-log-twice-through-a-folder", "calibrate rig_logs log.csv",
         r"the same record as", logs_folder("rig_logs", "log.csv")),
    # ---- messages: nothing before the one line ----------------------------------------------
    case("identify-lscf-refusal-without-progress", "identify log.csv --method lscf "
         "--band 1:1.01", r"log\.csv: band 0\.99875-1\.01125 Hz: 2 bins are too few for model "
         r"order 2"),  # the band as the diagram is fitted on it, widened by 1/8 at each end
    case("identify-truncated-tdms-without-warnings", "identify cut.tdms",
         r"cut\.tdms: not a readable TDMS file", tdms("whole.tdms"),
         truncated("whole.tdms", "cut.tdms")),
]


def test_corpus_covers_every_class():
    ids = [c.id for c in CASES]
    assert len(set(ids)) == len(ids) and len(ids) >= 50


@pytest.mark.parametrize("c", CASES, ids=[c.id for c in CASES])
def test_misuse_is_refused_in_one_line(c: Case, case_folder):  # noqa: F811
    work, scratch = case_folder
    for prepare in c.prepare:
        prepare(work)
    before = snapshot(work)
    run = run_forked(list(c.argv), work, scratch)
    check_refusal(c, run, before, snapshot(work))
    assert "Warning" not in run.stderr, run.stderr  # no library warning before the line


# --------------------------------------------------------------------------------------------
# Refusals that need a process of their own: a scheduler that never answers, a lock held


def _silent_port() -> tuple[socket.socket, int]:
    """A TCP port that accepts connections and never sends a byte."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list[socket.socket] = []

    def accept() -> None:
        while True:
            try:
                held.append(server.accept()[0])
            except OSError:
                return
    threading.Thread(target=accept, daemon=True).start()
    return server, server.getsockname()[1]


def test_a_scheduler_that_never_answers_is_refused_in_bounded_time(case_folder):  # noqa: F811
    work, scratch = case_folder
    server, port = _silent_port()
    before = snapshot(work)

    def run_with_a_short_timeout() -> None:
        import runpy

        import flexarm.plan.runner

        flexarm.plan.runner.SCHEDULER_TIMEOUT_S = 2.0  # 30 s in use; the same code path
        runpy.run_module("flexarm", run_name="__main__", alter_sys=True)

    argv = ["plan", "--theta2", "0", "--durations", "60", "--seeds", "1", "--scheduler",
            f"tcp://127.0.0.1:{port}", "--out", "pl"]
    try:
        run = run_forked(argv, work, scratch, target=run_with_a_short_timeout)
    finally:
        server.close()
    c = Case("plan-silent-scheduler", tuple(argv),
             rf"scheduler tcp://127\.0\.0\.1:{port}: no answer within 2 s", max_seconds=15)
    check_refusal(c, run, before, snapshot(work))


def test_a_second_calibrate_into_a_locked_folder_is_refused(case_folder):  # noqa: F811
    # two runs into one folder would mix a calibrated.toml of one with the tables of the
    # other; the second is refused while the first holds the folder (the lock of reproduce)
    work, scratch = case_folder
    (work / "cal.csv").write_text(CAL_CSV)
    code = textwrap.dedent(f"""
        import time
        from flexarm.tools import folder_lock
        with folder_lock({str(work / 'cal')!r}, "flexarm calibrate"):
            print("ready", flush=True)
            time.sleep(60)
    """)
    holder = subprocess.Popen([sys.executable, "-c", code], env=_env(), stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        before = snapshot(work)
        run = run_forked(["calibrate", "cal.csv", "--out", "cal"], work, scratch)
        c = Case("calibrate-locked", (), rf"cal: another flexarm calibrate is writing here "
                                         rf"\(pid {holder.pid}\)")
        check_refusal(c, run, before, snapshot(work))
    finally:
        holder.kill()
        holder.wait(10)


def test_a_failed_second_output_leaves_the_first_unwritten(case_folder):  # noqa: F811
    # the figure is written first in the command; the CSV refused at the end (a folder made
    # read-only between the check and the write is the case no check before can see)
    work, scratch = case_folder
    before = snapshot(work)

    def run_with_a_failing_csv() -> None:
        import runpy

        import flexarm.cli._identify_files as files  # where the identify command writes

        def fail(*args, **kwargs):
            raise OSError(28, "No space left on device")
        files.write_csv = fail
        runpy.run_module("flexarm", run_name="__main__", alter_sys=True)

    run = run_forked(["identify", "log.csv", "--plot", "f.png", "--csv", "fit.csv"], work,
                     scratch, target=run_with_a_failing_csv)
    c = Case("identify-second-output-fails", (), r"No space left on device")
    check_refusal(c, run, before, snapshot(work))


# --------------------------------------------------------------------------------------------
# Unusual but legitimate input: must succeed, valid JSON, inputs untouched


def _spreadsheet_table(folder: Path) -> None:
    """CAL_CSV as a spreadsheet saves it: UTF-8 with a byte-order mark, CRLF line ends, an
    extra column of notes."""
    lines = CAL_CSV.splitlines()
    lines = [lines[0] + ",note", *(f"{line},rig 2" for line in lines[1:])]
    (folder / "sheet.csv").write_bytes(b"\xef\xbb\xbf" + "\r\n".join(lines).encode() + b"\r\n")


def _run_ok(argv: list[str], work: Path, scratch: Path, outputs: tuple[str, ...] = ()):
    before = {k: v for k, v in snapshot(work).items() if k not in outputs}
    run = run_forked(argv, work, scratch)
    assert "Traceback" not in run.stderr + run.stdout, run.stderr[-3000:]
    assert run.status == 0, run.stderr[-2000:]
    assert "Warning" not in run.stderr, run.stderr[-2000:]
    after = snapshot(work)
    for name in outputs:
        assert after.pop(name, ("missing",))[0] == "file", f"{name} not written"
    assert after == before, _difference(before, after)
    return run


def test_a_spreadsheet_frequency_table_is_read(case_folder):  # noqa: F811
    work, scratch = case_folder
    _spreadsheet_table(work)
    (work / "plain.csv").write_text(CAL_CSV)
    sheet = strict_json(_run_ok(["calibrate", "sheet.csv", "--format", "json"], work,
                                scratch).stdout)
    plain = strict_json(_run_ok(["calibrate", "plain.csv", "--format", "json"], work,
                                scratch).stdout)
    # the same six frequencies: the same estimates to the last digit (the BOM, the CRLF and
    # the extra column change nothing)
    assert sheet["n_frequencies"] == plain["n_frequencies"] == 6
    assert [p["estimate"] for p in sheet["parameters"]] == \
        [p["estimate"] for p in plain["parameters"]]


def test_an_nptdms_record_beside_a_stale_index_is_read_from_the_file(case_folder):  # noqa: F811
    # npTDMS would take the metadata from rec.tdms_index (another recording: 50 Hz, 0 deg)
    work, scratch = case_folder
    tdms("rec.tdms")(work)
    stale_index("rec.tdms")(work)
    reference = strict_json(_run_ok(["identify", "log.csv", "--format", "json"], work,
                                    scratch).stdout)
    out = strict_json(_run_ok(["identify", "rec.tdms", "--format", "json"], work,
                              scratch).stdout)
    assert out["theta2_deg"] == 30.0
    assert out["resolution_hz"] == reference["resolution_hz"]  # 100 Hz, not 50 Hz
    assert any("rec.tdms_index beside the file was not used" in n for n in out["notes"])
    # the same samples as the CSV log: the same fit (CSV cells round-trip exactly)
    np.testing.assert_allclose([f["frequency_hz"] for f in out["fit"]],
                               [f["frequency_hz"] for f in reference["fit"]], rtol=1e-12)


def test_overwrite_replaces_every_output_together(case_folder):  # noqa: F811
    work, scratch = case_folder
    (work / "fit.csv").write_text("old fit\n")
    (work / "frf.csv").write_text("old frf\n")
    _run_ok(["identify", "log.csv", "--csv", "fit.csv", "--frf-csv", "frf.csv", "--overwrite"],
            work, scratch, outputs=("fit.csv", "frf.csv"))
    assert (work / "fit.csv").read_text().startswith("kind,mode,frequency_hz")
    assert (work / "frf.csv").read_text().startswith("frequency_hz")


def test_calibrate_leaves_the_users_other_files_in_its_folder(case_folder):  # noqa: F811
    work, scratch = case_folder
    (work / "cal.csv").write_text(CAL_CSV)
    (work / "cal").mkdir()
    (work / "cal" / "notes.md").write_text("my notes\n")
    before = snapshot(work)
    run = run_forked(["calibrate", "cal.csv", "--out", "cal", "--format", "json"], work,
                     scratch)
    assert run.status == 0, run.stderr[-2000:]
    after = snapshot(work)
    assert after["cal/notes.md"] == before["cal/notes.md"]
    from flexarm.cli.calibrate import OUTPUT_NAMES

    assert sorted(set(after) - set(before)) == sorted(f"cal/{n}" for n in OUTPUT_NAMES)
    # the same run again is refused (its files exist), and with --overwrite it succeeds
    again = run_forked(["calibrate", "cal.csv", "--out", "cal"], work, scratch)
    assert again.status == 2 and re.search(r"exists.*--overwrite", again.stderr)
    assert run_forked(["calibrate", "cal.csv", "--out", "cal", "--overwrite"], work,
                      scratch).status == 0
    assert sorted(p.name for p in work.iterdir() if p.name.startswith(".")) == []


def test_a_refused_plan_leaves_no_folder_and_a_rerun_is_not_refused(case_folder):  # noqa: F811
    # a plan whose task fails leaves nothing behind (no plan.json that would refuse a
    # plain rerun); measured in-process with a task function that refuses
    from flexarm.errors import ModelError
    from flexarm.parameters import load_parameters
    from flexarm.plan import PlanConfig, run_plan

    work, _ = case_folder

    def refuse(task, params, config):
        raise ModelError("a refused record")

    config = PlanConfig(theta2_deg=(0.0,), durations_s=(60.0,), n_seeds=1)
    start = time.monotonic()
    with pytest.raises(ModelError, match="a refused record"):
        run_plan(config, load_parameters(), work / "pl", n_workers=1, retries=0,
                 task_function=refuse)
    assert not (work / "pl").exists()
    assert time.monotonic() - start < 60
