"""Calibration of a link's EI from identified frequencies, on data of other models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexarm import servo
from flexarm.calibrate_chain import calibrate_chain_ei, chain_frequencies_from_logs
from flexarm.chain_parameters import load_chain_parameters
from flexarm.errors import ModelError, ParameterError
from flexarm.fem import fe_chain_modes
from flexarm.simulate_chain import simulate_chain_experiment

ROOT = Path(__file__).parent.parent
ONE_LINK = ROOT / "data" / "single_link_example.toml"
KP = 2.0


def test_ei_from_finite_element_frequencies_is_covered_by_its_interval():
    # Data: a 40-element FE model of the link with EI 20 % below the file's, held by its
    # servo's stiffness (eq. A3), modes 1-3 with relative noise 2e-4 (12 seeded draws).
    # Fit: the exact solver starting at the file's EI. The FE model's own error (40
    # elements, measured 1.3e-7 relative on mode 3 against the exact solver) is far below
    # the noise.
    arm = load_chain_parameters(ONE_LINK)
    truth = 0.8 * arm.link(1).flexural_rigidity
    k = [servo.servo_stiffness(arm.motor(1), KP)]
    fe = fe_chain_modes(arm.replace_link(1, flexural_rigidity=truth), [], 3,
                        joint_stiffness=k, n_elements=40).frequency_hz
    rng = np.random.default_rng(7)
    sigma = 2e-4 * fe
    covered, widths = 0, []
    for _ in range(12):
        f = fe + sigma * rng.standard_normal(3)
        fit = calibrate_chain_ei(f, sigma, arm, [], [KP], model="spring_hinged")
        covered += fit.ci95[0] <= truth <= fit.ci95[1]
        widths.append(fit.std / truth)
    # 95 % intervals: P(9 or fewer of 12 cover) = 2 %
    assert covered >= 10
    # f ~ sqrt(EI): std(EI)/EI ~ 2 x 2e-4 / sqrt(3) = 2.3e-4 for clamped-like modes
    assert 1.5e-4 < np.median(widths) < 3.5e-4
    assert fit.mode == (1, 2, 3) and fit.dof == 2


def test_ei_from_strain_gauge_logs_recovers_the_simulated_link():
    # Logs of the closed loop with EI 15 % below the file's, 1 % structural damping,
    # the root strain gauge identified (modes 2 and 3 of the closed loop, 21 and 59 Hz);
    # the fit starts at the file's EI. Seeds 10-14 (0-3 were used to try the method).
    arm = load_chain_parameters(ONE_LINK)
    truth = 0.85 * arm.link(1).flexural_rigidity
    wrong = arm.replace_link(1, flexural_rigidity=truth)
    covered, widths = 0, []
    for seed in range(10, 15):
        run = simulate_chain_experiment(wrong, [], [KP], 60.0, 200.0, seed=seed, n_modes=5,
                                        band_hz=(0.0, 60.0), damping_ratio=0.01,
                                        sensors={"root_strain": (1, 0.01, "strain")})
        path = Path(f"/tmp/flexarm_chain_calibrate_{seed}.csv")
        run.to_log(path)
        try:
            f, s, _ = chain_frequencies_from_logs([path], channel="root_strain",
                                                  band=(10.0, 70.0), n_peaks=2)
        finally:
            path.unlink()
        fit = calibrate_chain_ei(f, s, arm, [], [KP], n_modes=5, damping_ratio=0.01)
        covered += fit.ci95[0] <= truth <= fit.ci95[1]
        widths.append(fit.std / truth)
        assert abs(fit.start / truth - 1) > 1000 * fit.std / truth  # started far away
    assert covered >= 4  # P(3 or fewer of 5 cover a 95 % interval) = 2.3 %
    assert 3e-7 < np.median(widths) < 1e-5  # measured 1.5e-6 on seeds 0-3


def test_refusals():
    arm = load_chain_parameters(ONE_LINK)
    with pytest.raises(ParameterError, match="one std per frequency"):
        calibrate_chain_ei([20.0, 60.0], [0.01], arm, [], [KP])
    with pytest.raises(ParameterError, match="model"):
        calibrate_chain_ei([20.0], [0.01], arm, [], [KP], model="exact")
    with pytest.raises(ParameterError, match="servo gains"):
        calibrate_chain_ei([20.0], [0.01], arm, [], None)
    with pytest.raises(ModelError, match="no model mode"):
        calibrate_chain_ei([1000.0], [0.01], arm, [], [KP], model="clamped")


def test_cli_calibrate_writes_the_calibrated_n_link_file(tmp_path, capsys):
    import json

    from flexarm.cli import main

    arm = load_chain_parameters(ONE_LINK)
    truth = 0.85 * arm.link(1).flexural_rigidity
    logs = tmp_path / "logs"
    logs.mkdir()
    simulate_chain_experiment(arm.replace_link(1, flexural_rigidity=truth), [], [KP], 60.0,
                              200.0, seed=21, n_modes=5, band_hz=(0.0, 60.0),
                              damping_ratio=0.01,
                              sensors={"root_strain": (1, 0.01, "strain")},
                              out=logs / "a.csv")
    out = tmp_path / "cal"
    assert main(["calibrate", str(logs), "--params", str(ONE_LINK), "--free", "EI1",
                 "--channel", "root_strain", "--band", "10:70", "--n-peaks", "2",
                 "--out", str(out), "--format", "json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    lo, hi = payload["ci95"]
    assert lo <= truth <= hi and (hi - lo) / truth < 1e-4
    import tomllib

    again = tomllib.loads((out / "calibrated.toml").read_text())
    assert again["links"] == 1
    assert again["link1"]["flexural_rigidity"] == pytest.approx(payload["estimate"], rel=1e-15)
    assert sorted(p.name for p in out.iterdir()) == ["calibrated.toml", "calibration.json",
                                                     "calibration.png"]
    # the same command again refuses to replace the files
    code = main(["calibrate", str(logs), "--params", str(ONE_LINK), "--free", "EI1",
                 "--channel", "root_strain", "--out", str(out), "--quiet"])
    assert code == 2 and "exists" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--free", "EI1,tip_mass1"], "one link's flexural rigidity"),
    (["--free", "EI2"], "links 1 to 1"),
])
def test_cli_calibrate_refusals(tmp_path, capsys, argv, words):
    from flexarm.cli import main

    log = tmp_path / "a.csv"
    simulate_chain_experiment(load_chain_parameters(ONE_LINK), [], [KP], 10.0, seed=1,
                              n_modes=5, out=log)
    code = main(["calibrate", str(log), "--params", str(ONE_LINK), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err


def test_cli_calibrate_channel_needs_an_n_link_file(tmp_path, capsys):
    from flexarm.cli import main

    code = main(["calibrate", str(tmp_path), "--channel", "root_strain"])
    assert code == 2 and "N-link parameter file" in capsys.readouterr().err
