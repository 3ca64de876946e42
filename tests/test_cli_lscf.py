"""``flexarm identify --method lscf``: the diagram's poles start the fit; the diagram's files.

The virtual log is ``simulate_experiment(default_parameters(), 45 deg, 8.7, 600, 100, seed=1,
n_modes=8)`` (Table 2 arm, K_P 8.7 V/rad, as in test_lscf_virtual.py). Its references are
computed independently of the estimator: the closed-loop poles of
``compare.model_frequencies`` (the converged 12-mode model, which the fit resolves to within
1e-4 bin of, as test_lscf_virtual.py measures) for the fit, and the 8-mode model the log was
simulated with for the note naming a model mode the diagram did not select.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.compare import model_frequencies

IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"
THETA2_DEG = 45.0
KP = 8.7
BAND = "0.03:6"
PNG = b"\x89PNG\r\n\x1a\n"
# the target for the fit: within 0.1 bin of the closed-loop poles
FIT_TOLERANCE_BINS = 0.1


@pytest.fixture(scope="module")
def virtual_log(tmp_path_factory):
    from flexarm.simulate import simulate_experiment

    path = tmp_path_factory.mktemp("logs") / "virtual45.csv"
    return simulate_experiment(default_parameters(), math.radians(THETA2_DEG), kp=KP,
                               duration_s=600.0,
                               sample_rate_hz=100.0, seed=1, n_modes=8).to_log(path)


def _closed_loop_hz(n_model_modes: int = 12) -> np.ndarray:
    model = model_frequencies(default_parameters(), math.radians(THETA2_DEG), KP,
                              n_model_modes=n_model_modes)
    return np.asarray(model.closed_loop_hz[:3])


def _run(capsys, argv):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def test_lscf_on_a_virtual_log_fits_the_selected_modes_and_writes_the_diagram(
        tmp_path, capsys, virtual_log):
    png, table = tmp_path / "diagram.png", tmp_path / "diagram.csv"
    status, out, err = _run(capsys, [
        "identify", str(virtual_log), "--method", "lscf", "--lscf-diagram", "welch", "--band",
        BAND, "--format", "json", "--stabilisation", str(png), "--stabilisation", str(table)])
    assert status == 0, err
    payload = json.loads(out)
    assert payload["method"] == "lscf"
    lscf = payload["lscf"]
    selected = lscf["selected_poles"]
    assert selected, payload["notes"]
    bin_hz = payload["resolution_hz"]
    truth = _closed_loop_hz()
    # without --seed-from-model, one fit per selected pole, in the order of the poles
    assert len(payload["fit"]) == len(selected)
    for pole, fit in zip(selected, payload["fit"], strict=True):
        if pole["support"] == "data":
            assert pole["n_stable_orders"] >= len(lscf["orders"]) / 2   # the selection's rule
            assert pole["n_orders"] == pole["n_stable_orders"]         # a cluster: all stable
        mode = pole["model_mode"]
        assert mode is not None, pole                                # no spurious pole
        assert abs(fit["frequency_hz"] - truth[mode - 1]) < FIT_TOLERANCE_BINS * bin_hz
    # The Welch diagram (fitted on 0.015-6.75 Hz, the band widened by 1/8 of its width)
    # selects modes 2-3 from the data and mode 1, a bump two Welch bins wide, with the model's
    # support; the default diagram (the whole record, test below) selects all three from
    # the data.
    assert [(p["model_mode"], p["support"]) for p in selected] == [
        (1, "model"), (2, "data"), (3, "data")]
    assert any("lscf weights coherence" in n for n in payload["notes"])

    assert png.read_bytes()[:8] == PNG
    with table.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["kind", "order", "frequency_hz", "damping_ratio", "mac_previous",
                             "stable_frequency", "stable_damping", "stable_vector", "stable",
                             "n_stable_orders", "n_orders", "frequency_std_hz", "damping_ratio_std",
                             "model_mode", "support", "label", "sum_abs_frf", "coherence"]
    kinds = [r["kind"] for r in rows]
    assert kinds.count("pole") == lscf["n_poles"]
    assert kinds.count("selected") == len(selected)
    models = [(r["label"], int(r["model_mode"])) for r in rows if r["kind"] == "model"]
    assert models == [("exact clamped", 1), ("exact clamped", 2), ("exact clamped", 3),
                      ("closed loop", 1), ("closed loop", 2), ("closed loop", 3)]
    # the FRF behind the diagram: every bin of the band it was fitted on (0.03-6 Hz widened
    # by 1/8 of its width at each end, the lower end at least half of 0.03 Hz)
    frf = [float(r["frequency_hz"]) for r in rows if r["kind"] == "frf"]
    lo, hi = max(0.03 - 5.97 / 8, 0.015), 6.0 + 5.97 / 8
    assert len(frf) == math.floor(hi / bin_hz) - math.ceil(lo / bin_hz) + 1
    assert not list(tmp_path.glob(".*.tmp*"))


def test_at_0098_hz_mode_1_is_selected_with_the_models_support(capsys, virtual_log):
    # At 0.098 Hz the data alone never select mode 1 (0.18 Hz, 2 bins above 0 Hz, coherence
    # < 0.3; 0 of 24 logs, docs/identification.md); with the log's model (its header names
    # one) it is selected with the model's support: marked in the JSON, the table and a note.
    argv = ["identify", str(virtual_log), "--method", "lscf", "--lscf-diagram", "welch",
            "--band", BAND,
            "--resolution", "0.098"]
    f1 = _closed_loop_hz(8)[0]                  # the log's own model names the mode
    status, out, err = _run(capsys, [*argv, "--format", "json"])
    assert status == 0, err
    payload = json.loads(out)
    selected = payload["lscf"]["selected_poles"]
    assert [(p["model_mode"], p["support"]) for p in selected] == [
        (1, "model"), (2, "data"), (3, "data")]
    assert payload["lscf"]["model_modes_not_selected"] == []
    note = f"model mode 1 at {f1:.4f} Hz selected with the model's support"
    assert sum(n.startswith(note) for n in payload["notes"]) == 1
    assert not any("not selected" in n for n in payload["notes"])
    bin_hz = payload["resolution_hz"]
    # the model-supported pole lies in the model's interval, one bin either side
    assert abs(selected[0]["frequency_hz"] - f1) <= bin_hz
    got = np.array([f["frequency_hz"] for f in payload["fit"]])
    assert np.all(np.abs(got - _closed_loop_hz()) < FIT_TOLERANCE_BINS * bin_hz), got

    status, out, err = _run(capsys, argv)
    assert status == 0, err
    rows = [line for line in out.splitlines() if line.strip().startswith("mode 1 ")]
    assert rows and f"{selected[0]['frequency_hz']:.4f}*" in rows[0]
    assert any(line.startswith("* pole selected with the model's support") for line in
               out.splitlines())


def test_no_model_support_selects_from_the_data_alone(capsys, virtual_log):
    # the same log and resolution as above: without the model's support mode 1 is not
    # selected (the data alone: 0 of 24 logs at 0.098 Hz) and is named in a note instead
    argv = ["identify", str(virtual_log), "--method", "lscf", "--lscf-diagram", "welch",
            "--band", BAND,
            "--resolution", "0.098", "--no-model-support", "--format", "json"]
    status, out, err = _run(capsys, argv)
    assert status == 0, err
    payload = json.loads(out)
    selected = payload["lscf"]["selected_poles"]
    assert [(p["model_mode"], p["support"]) for p in selected] == [(2, "data"), (3, "data")]
    assert [m["model_mode"] for m in payload["lscf"]["model_modes_not_selected"]] == [1]
    f1 = _closed_loop_hz(8)[0]
    assert any(n.startswith(f"model mode 1 at {f1:.4f} Hz not selected by the diagram")
               for n in payload["notes"])
    assert not any("with the model's support" in n for n in payload["notes"])


def test_a_model_mode_not_selected_is_noted_and_seeded_only_on_request(capsys, virtual_log):
    # Orders 2-10 at 0.098 Hz put no pole near mode 1 at all (modes 2-3 are then selected
    # with the model's support): mode 1 is a note, and is fitted only on request.
    argv = ["identify", str(virtual_log), "--method", "lscf", "--lscf-diagram", "welch",
            "--band", BAND,
            "--resolution", "0.098", "--orders", "2:10:2", "--format", "json"]
    f1 = _closed_loop_hz(8)[0]
    note = f"model mode 1 at {f1:.4f} Hz not selected by the diagram"
    status, out, err = _run(capsys, argv)
    assert status == 0, err
    payload = json.loads(out)
    assert [p["model_mode"] for p in payload["lscf"]["selected_poles"]] == [2, 3]
    assert payload["lscf"]["model_modes_not_selected"][0]["model_mode"] == 1
    assert any(n.startswith(note) and "not fitted" in n for n in payload["notes"])
    assert len(payload["fit"]) == 2

    status, out, err = _run(capsys, [*argv, "--seed-from-model"])
    assert status == 0, err
    payload = json.loads(out)
    assert any(n.startswith(note) and "started at the model" in n for n in payload["notes"])
    bin_hz = payload["resolution_hz"]
    got = np.array([f["frequency_hz"] for f in payload["fit"]])
    assert np.all(np.abs(got - _closed_loop_hz()) < FIT_TOLERANCE_BINS * bin_hz), got


def test_the_table_names_the_starts_poles(capsys, virtual_log):
    status, out, err = _run(capsys, ["identify", str(virtual_log), "--method", "lscf",
                                     "--lscf-diagram", "welch", "--band", BAND,
                                     "--orders", "2:30:2"])
    assert status == 0, err
    assert "pole [Hz]" in out.splitlines()[1]


def test_hammer_record_in_600_to_1000_hz(tmp_path, capsys):
    png = tmp_path / "impact.png"
    status, out, err = _run(capsys, [
        "identify", str(IMPACT), "--column", "time_s=X_Value",
        "--column", "voltage_v=Force (N)", "--column", "tip_accel_m_s2=Acceleration (m/s^2)",
        "--separator", "tab", "--window", "boxcar", "--resolution", "3.125",
        "--band", "600:1000", "--method", "lscf", "--orders", "2:60:2", "--format", "json",
        "--stabilisation", str(png)])
    assert status == 0, err
    payload = json.loads(out)
    selected = [p["frequency_hz"] for p in payload["lscf"]["selected_poles"]]
    # Reference independent of flexarm: sdypy-EMA's LSCF on the same H1 (orders up to 60,
    # poles chosen near the peaks), 810.40, 850.56, 900.35 Hz (benchmarks/bench_lscf.py).
    # Each is selected within half a 3.125 Hz bin, with no approximate frequencies given.
    for f in (810.40, 850.56, 900.35):
        assert min(abs(np.array(selected) - f)) < 0.5 * 3.125, selected
    # 5 segments: too few averages to weight by the coherence
    assert any("lscf weights unit" in n for n in payload["notes"])
    assert png.read_bytes()[:8] == PNG


@pytest.mark.parametrize("resolution", ["0.049", "0.098"])
def test_the_default_diagram_of_a_long_noise_record_is_the_whole_record(capsys, virtual_log,
                                                                         resolution):
    # 600 s at 0.049/0.098 Hz: 57/116 Welch averages, so the default ("auto") builds the
    # diagram on the whole-record ratio Y/U, where mode 1 (a 16th to a 22nd of a 0.098 Hz
    # bin wide) is no leakage bump. From the data alone (no model support) it selects
    # exactly the three modes in 0.03-6 Hz at both resolutions, each fit within 0.1 bin of
    # the closed loop (the rig logs of tests/test_identify_ssi.py are the independent check;
    # this is the project's own log, where the Welch diagram misses mode 1 at 0.098 Hz).
    status, out, err = _run(capsys, [
        "identify", str(virtual_log), "--method", "lscf", "--band", BAND, "--no-model-support",
        "--resolution", resolution, "--format", "json"])
    assert status == 0, err
    payload = json.loads(out)
    assert any("lscf diagram on the whole-record ratio Y/U" in n and "averaged" in n
               for n in payload["notes"]), payload["notes"]
    got = np.array([f["frequency_hz"] for f in payload["fit"]])
    assert got.size == 3, (got, payload["notes"])
    assert np.all(np.abs(got - _closed_loop_hz()) < FIT_TOLERANCE_BINS * payload["resolution_hz"])
