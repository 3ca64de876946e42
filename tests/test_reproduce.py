"""``flexarm reproduce --quick``: the outputs exist, and the report's numbers are those of
the solver and identification they come from (recomputed here through the public API)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from flexarm import default_parameters
from flexarm.cli import build_parser, main
from flexarm.compare import model_frequencies
from flexarm.experiments import figure3
from flexarm.formatting import finite_json
from flexarm.identify import identify_log
from flexarm.identify.records import read_log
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
    simulate_experiment(default_parameters(), math.radians(30), kp=8.7, duration_s=200.0,
                        sample_rate_hz=100.0,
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
    assert not list(out.parent.rglob("*flexarm-tmp*"))  # no temporaries, files or folders
    assert not list(out.parent.glob("*flexarm-lock"))  # the lock is gone with the run
    assert (out / ".flexarm-reproduce").is_file()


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
        assert log.theta2_deg == float(r["theta2_deg"])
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
    simulate_experiment(default_parameters(), 0.0, kp=8.7, duration_s=300.0, sample_rate_hz=100.0,
                        seed=1999,
                        n_modes=8).to_log(again)
    assert again.read_bytes() == (out / "logs" / "virtual_theta00.0.csv").read_bytes()


def test_user_logs_reach_summary_and_report_with_the_closed_loop(run, table2):
    """The user log was simulated at 30 deg, K_P = 8.7, with simulate_experiment's default
    model size; its header says so, and the closed-loop column is that model's poles."""
    out, s = run
    user = s["user_logs"]
    header = read_log(out.parent / "mylogs" / "rig_30deg.csv").metadata
    # math.degrees(math.radians(30)) is 29.999999999999996: 1e-12 allows that round trip
    assert user["files"]["rig_30deg.csv"] == {
        "theta2_deg": pytest.approx(30.0, rel=1e-12), "closed_loop_kp_v_per_rad": 8.7,
        "closed_loop_model_modes": header["n_modes"], "closed_loop_from": "log header"}
    model = model_frequencies(table2, math.radians(30), 8.7, n_modes=3,
                              n_model_modes=header["n_modes"])
    rows = user["rows"]
    assert rows and all(r["closed_loop_hz"] is not None for r in rows)
    for r in rows:
        # the closed-loop pole nearest the clamped mode of the row (ratio distance)
        near = min(model.closed_loop_hz, key=lambda f, r=r: abs(math.log(
            f / r["exact_clamped_hz"])))
        assert r["closed_loop_hz"] == pytest.approx(near, rel=1e-9)
    # the log came from this very model: every fit of mode 2 (a strong, isolated peak)
    # lies within 1 % of its pole (the virtual study measures ~0.1 % at 200-600 s)
    fits = [r for r in rows if r["mode"] == 2 and r["fit_hz"] is not None]
    assert fits and all(abs(r["fit_hz"] / r["closed_loop_hz"] - 1) < 0.01 for r in fits)
    report = (out / "report.md").read_text()
    assert "## Your logs" in report and "| rig_30deg.csv | 30 |" in report
    assert user["fit_vs_closed_loop"]["2"]["0.049"]["worst_pct"] is not None


def test_confidence_intervals_are_printed_to_their_width(run):
    out, _ = run
    report = (out / "report.md").read_text()
    rows = [r for r in _rows(out / "figure3_identified.csv") if r["fit_ci95_lo_hz"]]
    assert rows
    for r in rows:
        lo, hi = float(r["fit_ci95_lo_hz"]), float(r["fit_ci95_hi_hz"])
        # two significant figures of the width: 10^(floor(log10 w) - 1) decides the decimals
        decimals = max(0, 1 - math.floor(math.log10(hi - lo)))
        text = f"[{lo:.{decimals}f}, {hi:.{decimals}f}]"
        assert text in report
        assert f"{lo:.{decimals}f}" != f"{hi:.{decimals}f}"


def test_the_length_conclusion_is_computed(run, table2):
    """L for which eq. (A4), xi = k L / EI, gives the paper's K_P: L = xi EI / (K_P b),
    b = N_g K_m / R_a, written out from Table 2 here."""
    out, s = run
    for name, link, kp in (("shoulder", 1, 8.7), ("elbow", 2, 43.9)):
        m = table2.motor(link)
        b = m.gear_ratio * m.torque_constant / m.armature_resistance
        expected = 50.0 * table2.link(link).flexural_rigidity / (kp * b)
        assert s["length_for_paper_kp_m"][name] == pytest.approx(expected, rel=1e-12)
        assert f"L = {expected:.3g} m for the {name}" in (out / "report.md").read_text()


def test_summary_json_is_strict_json(run):
    out, _ = run

    def refuse(name):
        raise ValueError(f"non-finite {name} in summary.json")

    json.loads((out / "summary.json").read_text(), parse_constant=refuse)


def test_finite_json_replaces_every_non_finite_number():
    value = {"a": float("nan"), 2: [np.inf, np.float64(-np.inf), 1.5],
             "b": np.array([1.0, np.nan]), "c": (np.int64(3), None, "x")}
    clean, replaced = finite_json(value)
    assert clean == {"a": None, "2": [None, None, 1.5], "b": [1.0, None], "c": [3, None, "x"]}
    assert replaced == ["a", "2[0]", "2[1]", "b[1]"]  # said, so a caller can note them
    json.dumps(clean, allow_nan=False)


def test_help_explains_every_option_without_markup(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices["reproduce"]
    for action in sub._actions:
        assert action.help, action.option_strings
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = capsys.readouterr().out
    for markup in ("``", ":func:", ":class:", ":mod:", ".. "):
        assert markup not in text


def test_bad_logs_folder_is_one_line(capsys, tmp_path):
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "o"), "--logs",
                 str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--logs must be a folder" in err[0]
