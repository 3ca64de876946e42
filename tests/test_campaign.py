"""The campaign pipeline of the library (flexarm.identify.campaign.identify_campaign) gives
what ``flexarm identify`` prints, on the shipped hammer record, a simulated two-input log and
a simulated three-accelerometer log; and checks of its own against references the pipeline
does not compute (the hammer's physical poles, the closed loop's eigenvalues).

The CLI's figures are taken from its JSON in the same test (never typed in): the command and
the library must agree to the last digit, since the command is meant to call the library.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexarm.cli import main
from flexarm.errors import IdentificationError, LogFormatError, ParameterError
from flexarm.identify import zero_coherence_level
from flexarm.identify.campaign import ImpactTest, check_same_configuration, identify_campaign
from flexarm.identify.records import read_log, read_measurement

IMPACT = Path(__file__).resolve().parents[1] / "data" / "impact_test_1.tsv"
IMPACT_COLUMNS = {"time_s": "X_Value", "voltage_v": "Force (N)",
                  "tip_accel_m_s2": "Acceleration (m/s^2)"}
IMPACT_ARGV = [f"--column={k}={v}" for k, v in IMPACT_COLUMNS.items()]


def _cli(capsys, *argv):
    assert main(["identify", *map(str, argv), "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def _same_fits(payload: dict, result) -> None:
    """The library's peaks and fits are the command's, to the last digit (JSON layout: a
    number that is not finite is null in both)."""
    library = result.to_dict()
    for key in ("peaks", "fit", "n_averages", "resolution_hz", "n_records", "band_hz"):
        assert library.get(key) == payload.get(key), key
    assert payload["fit"], payload   # the comparison compares something


@pytest.mark.parametrize("window", ["force", "exponential"])
def test_hammer_record_as_the_command_and_the_strong_modes(capsys, window):
    argv = [IMPACT, *IMPACT_ARGV, "--resolution", "4", "--band", "700:1000", "--select",
            "prominent", "--window", window]
    payload = _cli(capsys, *argv)
    log = read_measurement(IMPACT, columns=IMPACT_COLUMNS)
    result = identify_campaign([log], resolution_hz=4.0, band=(700.0, 1000.0),
                               select="prominent", impact=ImpactTest(window=window))
    _same_fits(payload, result)
    library = result.to_dict()
    assert library["notes"] == payload["notes"]   # no note of this run names an option
    if window == "exponential":
        assert library["exponential_window"] == payload["exponential_window"]
        assert [f["damping_ratio_windowed"] for f in library["fit"]] == [
            f["damping_ratio_windowed"] for f in payload["fit"]]
        table = result.to_dataframe()
        assert table["fit_damping_ratio_windowed"].tolist() == list(result.windowed_damping)
        # the window only adds damping: the windowed damping is above the corrected one
        assert all(w > f.damping_ratio for w, f in zip(result.windowed_damping,
                                                      result.identification.fits, strict=True))
    else:
        assert result.exponential_window is None and "exponential_window" not in payload
    # Independent: the strong modes of this structure, 810.4, 851.5 and 900.0 Hz (the
    # physical poles of the five hits of the measurement, docs/identification.md), within
    # 0.3 Hz, the target stated there. Measured: within 0.14 Hz (exponential, 900.14 Hz).
    fitted = np.array([f.frequency_hz for f in result.identification.fits])
    for f in (810.4, 851.5, 900.0):
        assert np.min(np.abs(fitted - f)) < 0.3, (f, fitted)


def test_hammer_hits_cut_at_a_trigger(tmp_path, capsys):
    """Two copies of the hit in one file, cut at 20 % of the peak: two records averaged; the
    library and the command agree, and each hit gives the strong modes."""
    data = np.loadtxt(IMPACT, skiprows=3)
    two = np.vstack([data, data])
    two[:, 0] = np.arange(two.shape[0]) / 25600.0
    path = tmp_path / "two_hits.tsv"
    np.savetxt(path, two, delimiter="\t", header="\t".join(IMPACT_COLUMNS.values()),
               comments="", fmt="%.9g")
    level = 0.2 * float(np.abs(data[:, 1]).max())
    payload = _cli(capsys, path, *IMPACT_ARGV, "--resolution", "4", "--band", "700:1000",
                   "--select", "prominent", "--window", "exponential", "--trigger", level,
                   "--pre-trigger", 16)
    impact = ImpactTest(window="exponential", trigger=level, pre_trigger=16)
    result = identify_campaign([read_measurement(path, columns=IMPACT_COLUMNS)],
                               resolution_hz=4.0, band=(700.0, 1000.0), select="prominent",
                               impact=impact)
    _same_fits(payload, result)
    assert result.identification.estimate.n_records == 2
    fitted = np.array([f.frequency_hz for f in result.identification.fits])
    for f in (810.4, 851.5, 900.0):
        assert np.min(np.abs(fitted - f)) < 0.3, (f, fitted)


@pytest.fixture(scope="module")
def two_input_log(tmp_path_factory):
    from flexarm import default_parameters
    from flexarm.simulate import simulate_experiment

    path = tmp_path_factory.mktemp("campaign") / "both.csv"
    simulate_experiment(default_parameters(), math.radians(45.0), kp=8.7, duration_s=200.0,
                        sample_rate_hz=100.0, seed=7,
                        kp2=43.9, excite="both", out=path)
    return path


def test_two_input_log_as_the_command_and_the_loops_modes(two_input_log, capsys):
    payload = _cli(capsys, two_input_log)
    # the command's default resolution (the paper's first), as its JSON states it
    result = identify_campaign([read_log(two_input_log)],
                               resolution_hz=payload["requested_resolution_hz"])
    assert result.excitation == "both"
    _same_fits(payload, result)
    assert result.to_dict()["two_input"] == payload["two_input"]
    # Independent: the eigenvalues of the two-servo closed loop's state matrix (numpy, not
    # the identification). Each input's peaks (the library's rule on |H_1j| with the
    # multiple coherence's floor) lie within one bin of the three lowest lightly damped
    # modes: a peak is a bin of the grid (half a bin) and leakage of a lightly damped mode
    # moves it by up to about a bin (measured here: at most 0.38 bin, mode 3).
    from flexarm import default_parameters
    from flexarm.statespace import closed_loop

    a = np.asarray(closed_loop(default_parameters(), math.radians(45.0), (8.7, 43.9),
                               n_modes=5).A)
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    f_ref = np.sort(np.abs(lam[-lam.real / np.abs(lam) < 0.1]) / (2 * np.pi))[:3]
    bin_hz = result.two_input.matrix.resolution_hz
    table = result.two_input.to_dataframe()
    assert table["input"].tolist() == ["v1"] * 3 + ["v2"] * 3
    for name, peaks in result.two_input.peaks:
        found = np.array([p.frequency_hz for p in peaks])
        assert found.size == 3, (name, found)
        assert np.max(np.abs(found - f_ref)) <= bin_hz, (name, found, f_ref)
        # the coherence floor was applied: zero coherence's 5 % level over the averages
        floor = zero_coherence_level(result.two_input.matrix.n_averages)
        assert all(p.coherence >= floor for p in peaks), (floor, peaks)


@pytest.fixture(scope="module")
def three_channel_log(tmp_path_factory):
    from test_cli_identify_channels import _record, _write

    params, positions, v, y = _record(seed=11, seconds=200.0)
    path = tmp_path_factory.mktemp("campaign") / "three.csv"
    _write(path, v, y, positions, header_outputs=True)
    return path, params, positions


def test_three_channels_as_the_command_and_the_model_mac(three_channel_log, capsys):
    from flexarm.compare import LogModel
    from flexarm.compare.campaign import mac_against_model
    from flexarm.identify.records import G_M_S2

    path, params, positions = three_channel_log
    payload = _cli(capsys, path, "--sensitivity", "mid1_v=100mV/g", "--position",
                   "elbow_accel_m_s2=link1:0.5", "--position", "mid1_v=link1:0.25")
    log = read_log(path)
    names = list(log.channels)
    # the channels in m/s^2: mid1_v is logged in volts through a 100 mV/g sensor
    scale = {"tip_accel_m_s2": 1.0, "elbow_accel_m_s2": 1.0, "mid1_v": G_M_S2 / 0.1}
    responses = [np.column_stack([log.channels[n] * scale[n] for n in names])]
    result = identify_campaign([log], resolution_hz=payload["requested_resolution_hz"],
                               responses=responses)
    _same_fits(payload, result)
    library = result.shapes.to_dict()
    command = payload["mode_shapes"]
    assert library["outputs"] == command["outputs"] == names
    assert [m["shape"] for m in library["modes"]] == [m["shape"] for m in command["modes"]]
    # the MAC against the model at the sensors (the positions in the order of the
    # channels) and the header's model (5 modes, modal damping 0.01), through compare: the
    # command's numbers
    found = mac_against_model(result.shapes, params, math.radians(45.0),
                              [positions[0], (1, 0.5), (1, 0.25)], kp=8.7,
                              log_model=LogModel.from_metadata(log.metadata))
    assert [None if m is None else m["mac"] for m in found] == [m["mac"]
                                                               for m in command["modes"]]
    # Independent of the fit: the identified shapes of modes 1-3 are told apart by the three
    # sensors (auto-MAC off the diagonal well below 1; measured at most 0.28), and each
    # matches the model's shape (MAC >= 0.99, the target of the multi-channel work; measured
    # 0.9934, 0.9965, 0.9979 on this seed)
    table = result.shapes.to_dataframe()
    assert len(table) == 3 * len(result.shapes.modes)
    assert table["shape_abs"].tolist() == [s["abs"] for m in command["modes"] for s in m["shape"]]
    auto = result.shapes.auto_mac()
    first = [i for i, m in enumerate(found) if m is not None and m["model_mode"] <= 3]
    assert len(first) == 3
    assert np.allclose(np.diag(auto), 1.0)
    assert max(auto[i, j] for i in first for j in first if i != j) < 0.5
    assert all(found[i]["mac"] >= 0.99 for i in first)


def test_refusals_name_the_record_or_the_option(tmp_path, two_input_log):
    log = read_log(two_input_log)
    with pytest.raises(ParameterError, match=r"both inputs takes estimator='H1'"):
        identify_campaign([log], estimator="H2")
    with pytest.raises(ParameterError, match=r"excited on v2 takes the default method='peaks'"):
        identify_campaign([log], method="lscf")
    with pytest.raises(ParameterError, match=r"pre_trigger=5: applies with trigger"):
        ImpactTest(pre_trigger=5)
    with pytest.raises(ParameterError, match=r"impact window 'hann'"):
        ImpactTest(window="hann")
    with pytest.raises(IdentificationError, match="no record given"):
        identify_campaign([])
    hammer = read_measurement(IMPACT, columns=IMPACT_COLUMNS)
    with pytest.raises(IdentificationError, match=r"no complete hit at trigger=1e\+06"):
        identify_campaign([hammer], impact=ImpactTest(trigger=1e6))
    with pytest.raises(LogFormatError, match="not the configuration of"):
        check_same_configuration([hammer, log])


def test_campaign_imports_nothing_of_the_arm():
    """The layer rule: the campaign module imports nothing of the arm, not even inside a
    function (its own import statements, read from its source)."""
    import ast

    import flexarm.identify.campaign as campaign

    arm = {"parameters", "paper", "modes", "servo", "statespace", "simulate", "compare",
           "dynamic_stiffness", "fem", "chain", "printed", "response", "sensors", "excitation",
           "move", "calibrate", "plan", "shaping", "experiments", "cli"}
    tree = ast.parse(Path(campaign.__file__).read_text(encoding="utf-8"))
    names = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
             for alias in node.names]
    names += [node.module for node in ast.walk(tree)
              if isinstance(node, ast.ImportFrom) and node.module]
    inside = [n for n in names if n.startswith("flexarm.")]
    assert inside, names   # the check reads the module's imports at all
    assert not [n for n in inside if n.split(".")[1] in arm], inside
