"""``flexarm reproduce --quick``: the outputs exist, and the report's numbers are those of
the solver and identification they come from (recomputed here through the public API)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.experiments import figure3
from flexarm.identify import identify_log
from flexarm.logs import read_log
from flexarm.modes import eigenfrequencies
from flexarm.printed import printed_eigenfrequencies
from flexarm.servo import gain_for_xi
from flexarm.simulate import simulate_experiment

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    base = tmp_path_factory.mktemp("reproduce")
    user = base / "mylogs"
    user.mkdir()
    simulate_experiment(default_parameters(), math.radians(30), 8.7, 200.0, 100.0,
                        seed=5).to_log(user / "rig_30deg.csv")
    out = base / "results"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["reproduce", "--quick", "--out", str(out), "--logs", str(user),
                     "--quiet", "--format", "json"])
    assert code == 0
    return out, json.loads(buf.getvalue())


def _rows(path):
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_every_output_is_written(run):
    out, _ = run
    for name in ("figure3.png", "figure_a2.png", "gain_map.png", "printed_bcs.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000, name
    for name in ("figure3_exact.csv", "figure3_closed_loop.csv", "figure3_identified.csv",
                 "figure3_user_logs.csv", "figure_a2.csv", "figure_a2_kp_xi50.csv",
                 "gain_map.csv", "elbow_lock.csv", "printed_bcs.csv", "report.md",
                 "summary.json"):
        assert (out / name).stat().st_size > 0, name
    assert sorted(p.name for p in (out / "logs").iterdir()) == [
        "virtual_theta00.0.csv", "virtual_theta90.0.csv"]
    assert not list(out.rglob("*.tmp*"))  # atomic writes leave no temporaries


def test_stdout_json_is_the_summary_file(run):
    out, printed = run
    assert printed == json.loads((out / "summary.json").read_text())


def test_mode2_fall_and_changes_recomputed(run, table2):
    out, s = run
    f = eigenfrequencies(table2, [0.0, math.pi / 2], 3).frequency_hz
    change = 100 * (f[1] - f[0]) / f[0]
    assert s["change_0_to_90_pct"] == pytest.approx(change, rel=1e-9)
    assert s["mode2_fall_pct"] == pytest.approx(-change[1], rel=1e-9)
    assert f"{-change[1]:.1f} %" in (out / "report.md").read_text()


def test_kp_for_xi50_recomputed(run, table2):
    _, s = run
    assert s["kp_for_xi50"]["shoulder"]["L = L1 + L2"] == pytest.approx(
        gain_for_xi(table2, 1, 50.0))
    assert s["kp_for_xi50"]["elbow"]["L = L_l"] == pytest.approx(
        gain_for_xi(table2, 2, 50.0, table2.link2.length))


def test_identified_rows_recomputed_from_the_logs(run):
    out, _ = run
    rows = [r for r in _rows(out / "figure3_identified.csv") if r["peak_hz"]]
    assert rows, "the virtual experiment identified nothing"
    for r in rows[:3]:
        log = read_log(out / "logs" / r["source"])
        assert log.elbow_angle_deg == float(r["theta2_deg"])
        ident = identify_log(log, resolution_hz=float(r["requested_resolution_hz"]), n_peaks=3,
                             band=figure3.QUICK.band_hz)
        peaks = [p.frequency_hz for p in ident.peaks]
        assert min(abs(p - float(r["peak_hz"])) for p in peaks) < 1e-9


def test_user_logs_are_overlaid_with_their_header_angle(run):
    out, _ = run
    rows = _rows(out / "figure3_user_logs.csv")
    assert {r["source"] for r in rows} == {"rig_30deg.csv"}
    assert {float(r["theta2_deg"]) for r in rows} == {30.0}


def test_printed_changes_recomputed(run, table2):
    _, s = run
    exact = eigenfrequencies(table2, 0.0, 3).frequency_hz[0]
    printed = printed_eigenfrequencies(table2, 0.0, 3)
    assert np.array(s["printed_change_pct_clamped"]["0"]) == pytest.approx(
        100 * (printed - exact) / exact, rel=1e-8)


def test_virtual_logs_are_deterministic(run):
    out, _ = run
    again = out.parent / "again.csv"
    simulate_experiment(default_parameters(), 0.0, 8.7, 300.0, 100.0, seed=1999,
                        n_modes=8).to_log(again)
    assert again.read_bytes() == (out / "logs" / "virtual_theta00.0.csv").read_bytes()


def test_bad_logs_folder_is_one_line(capsys, tmp_path):
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "o"), "--logs",
                 str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--logs must be a folder" in err[0]
