"""p-LSCF estimator, stabilisation diagram and automatic pole selection (flexarm.identify.lscf).

The reference is a structure written here in closed form: three outputs, two inputs (at outputs
0 and 2), real normal modes ``psi``, receptance residues ``R_k = psi_k psi_k[inputs]^T /
(2 i omega_d,k)`` scaled to a chosen peak, ``H = sum_k R_k / (i w - s_k) + conj``. Five modes in
the band 20-180 Hz: 40 Hz; 80 and 80.8 Hz (1 % apart, distinct shapes); 120 Hz; 135 Hz with a
peak 40 dB below that of its neighbour at 120 Hz; and a sixth mode at 400 Hz outside the band,
which the residual terms must absorb. Nothing here is taken from the code's output.
"""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from flexarm.errors import IdentificationError, ParameterError
from flexarm.identify import lscf as lscf_module
from flexarm.identify.lscf import lscf, lscf_diagram, lscf_poles
from flexarm.identify.shapes import ModeShapes, mac, modal_residues
from flexarm.identify.stabilisation import select_poles

F_N = np.array([40.0, 80.0, 80.8, 120.0, 135.0, 400.0])            # [Hz]
ZETA = np.array([0.010, 0.008, 0.008, 0.010, 0.010, 0.010])       # [-]
PEAK = np.array([1.0, 1.0, 1.0, 1.0, 0.01, 1.0])  # max |R| / |Re s|: 135 Hz is 40 dB weaker
PSI = np.array([[1.0, 0.8, 0.5], [1.0, 0.5, -0.8], [0.6, -1.0, 0.4],
                [0.7, -0.4, 1.0], [-0.5, 1.0, 0.9], [1.0, -1.0, 1.0]])
INPUTS = [0, 2]
BAND = (20.0, 180.0)
IN_BAND = slice(0, 5)
FREQ = np.arange(0.0, 250.0 + 1e-9, 0.1)                           # [Hz], 0.1 Hz bins
ORDERS = range(4, 41, 2)


def true_poles() -> np.ndarray:
    wn = 2 * np.pi * F_N
    return wn * (-ZETA + 1j * np.sqrt(1 - ZETA ** 2))


def true_residues() -> np.ndarray:
    s = true_poles()
    r = np.array([np.outer(PSI[k], PSI[k, INPUTS]) / (2j * s[k].imag) for k in range(s.size)])
    peak = np.abs(r).max(axis=(1, 2)) / -s.real
    return r * (PEAK / peak)[:, None, None]


def closed_form_frf(frequency_hz: np.ndarray) -> np.ndarray:
    iw = 2j * np.pi * frequency_hz
    s, r = true_poles(), true_residues()
    return (np.einsum("fk,koi->foi", 1 / (iw[:, None] - s), r)
            + np.einsum("fk,koi->foi", 1 / (iw[:, None] - np.conj(s)), np.conj(r)))


H = closed_form_frf(FREQ)


def noisy(seed: int, snr_db: float = 40.0, frf: np.ndarray = H) -> np.ndarray:
    """``frf`` plus circular complex Gaussian noise, per channel at ``snr_db`` below the rms of
    that channel's |H| over the band."""
    band = (FREQ >= BAND[0]) & (FREQ <= BAND[1])
    rms = np.sqrt(np.mean(np.abs(frf[band]) ** 2, axis=0))
    rng = np.random.default_rng(seed)
    noise = (rng.standard_normal(frf.shape) + 1j * rng.standard_normal(frf.shape)) / np.sqrt(2)
    return frf + noise * rms * 10 ** (-snr_db / 20)


def relative_error(estimated, true) -> float:
    return float(np.max(np.abs(np.asarray(estimated) - true) / np.abs(true)))


def test_closed_form_is_what_it_says():
    # the 40 dB claim and the 1 % spacing, checked on the closed form itself
    s, r = true_poles(), true_residues()
    assert np.abs(r[4]).max() / -s[4].real == pytest.approx(
        0.01 * np.abs(r[3]).max() / -s[3].real, rel=1e-12)
    assert F_N[2] / F_N[1] - 1 == pytest.approx(0.01)


# --- one order ---------------------------------------------------------------------------

@pytest.mark.parametrize("order", [20, 30, 40])
def test_noise_free_poles_to_1e6(order):
    # The z-domain model of order n only approximates the continuous modal sum, so the poles
    # converge with the order; at 20 the worst of the five is ~1e-9, the target is 1e-6.
    est = lscf_poles(FREQ, H, order, band=BAND)
    s_true = true_poles()[IN_BAND]
    nearest = [est.pole[np.argmin(np.abs(est.pole - s))] for s in s_true]
    assert relative_error(nearest, s_true) < 1e-6


def test_low_order_pole_is_an_approximation():
    # the test above can fail: at order 6 the weak mode is still 2 % off (measured 2.2e-2)
    est = lscf_poles(FREQ, H, 6, band=BAND)
    s5 = true_poles()[4]
    assert np.min(np.abs(est.pole - s5)) / abs(s5) > 1e-3


def test_participation_factors_are_the_input_rows_of_the_shapes():
    # H = sum psi_k l_k^T / (i w - s_k): l_k is proportional to psi_k[inputs]
    est = lscf_poles(FREQ, H, 30, band=BAND)
    for k in range(5):
        j = np.argmin(np.abs(est.pole - true_poles()[k]))
        assert mac(est.participation[j], PSI[k, INPUTS]) > 1 - 1e-9
        assert mac(est.mode_shape[j], PSI[k]) > 1 - 1e-9


def test_conjugated_frf_has_no_stable_pole():
    # the exp(-i w t) convention mistake (conj of H) puts every physical pole at Re s > 0
    est = lscf_poles(FREQ, np.conj(H), 20, band=BAND)
    for f in F_N[IN_BAND]:
        assert not np.any(np.abs(est.frequency_hz - f) < 0.05)


def test_residues_with_the_true_poles():
    # LSFD with the exact poles: the residues of the closed form. The 400 Hz mode outside the
    # band is absorbed by the residual terms only approximately (its x^4 term is left), which
    # limits the agreement: measured 4e-4 for the four strong modes, 1.5e-2 for the weak one.
    fit = modal_residues(FREQ, H, true_poles()[IN_BAND], band=BAND)
    r = true_residues()[IN_BAND]
    for k, tol in enumerate([1e-3, 1e-3, 1e-3, 1e-3, 3e-2]):
        assert np.abs(fit.residues[k] - r[k]).max() / np.abs(r[k]).max() < tol
        assert mac(fit.mode_shape[k], PSI[k]) > 0.999
    rebuilt = fit.synthesize(FREQ[(FREQ >= 20) & (FREQ <= 180)])
    inside = H[(FREQ >= 20) & (FREQ <= 180)]
    assert np.abs(rebuilt - inside).max() < 1e-3 * np.abs(inside).max()


# --- stabilisation and selection ---------------------------------------------------------

def test_stability_flags_follow_their_definition():
    d = lscf_diagram(FREQ, noisy(0), ORDERS, band=BAND)
    assert np.array_equal(d.orders, np.arange(4, 41, 2))
    for i in range(d.order.size):
        prev = np.flatnonzero(d.order == d.order[i] - 2)
        if d.order[i] == 4 or prev.size == 0:
            assert not (d.stable_frequency[i] or d.stable_damping[i] or d.stable_vector[i])
            continue
        j = prev[np.argmin(np.abs(d.frequency_hz[prev] - d.frequency_hz[i]))]
        df = abs(d.frequency_hz[i] - d.frequency_hz[j]) / d.frequency_hz[j]
        dz = abs(d.damping_ratio[i] - d.damping_ratio[j]) / d.damping_ratio[j]
        v = np.vdot(d.mode_shape[j], d.mode_shape[i])
        m = abs(v) ** 2 / (np.vdot(d.mode_shape[i], d.mode_shape[i]).real
                           * np.vdot(d.mode_shape[j], d.mode_shape[j]).real)
        assert d.stable_frequency[i] == (df < 0.01)
        assert d.stable_damping[i] == (dz < 0.05)
        assert d.stable_vector[i] == (m > 0.98)
    assert np.all((d.frequency_hz >= 20) & (d.frequency_hz <= 180) & (d.damping_ratio > 0))


@pytest.fixture(scope="module")
def noise_free_diagram():
    return lscf_diagram(FREQ, H, ORDERS, band=BAND)


def test_noise_free_selection_is_exact():
    res = lscf(FREQ, H, ORDERS, band=BAND)
    assert len(res.poles) == 5
    # medians over ~17 orders, all converged: measured 1.2e-12 (weak mode)
    assert relative_error([p.pole for p in res.poles], true_poles()[IN_BAND]) < 1e-6
    for k, p in enumerate(res.poles):
        assert mac(p.mode_shape, PSI[k]) > 0.9999
        assert p.n_stable_orders >= 10


def test_contribution_of_isolated_modes_is_one_and_the_rule_loses_the_weak_mode():
    # An isolated mode's own term is the FRF at its peak: contribution 1 (40 and 120 Hz,
    # measured 0.997 and 1.000; the other modes' tails add well under 1 % there). The mode
    # 40 dB below its neighbour peaks at 0.01 on the neighbours' flanks (|H| about 0.05 at
    # 135 Hz): contribution 0.2, so min_contribution=0.5 drops it; the rule is for
    # leakage-bias poles (tests/test_lscf_virtual.py), not a default.
    res = lscf(FREQ, H, ORDERS, band=BAND)
    c = np.array([p.contribution for p in res.poles])
    assert np.all(np.abs(c[[0, 3]] - 1) < 0.01), c
    assert 0.1 < c[4] < 0.3, c
    kept = lscf(FREQ, H, ORDERS, band=BAND, min_contribution=0.5).poles
    assert np.allclose([p.frequency_hz for p in kept], F_N[:4], rtol=1e-6)


@pytest.fixture(scope="module")
def forty_db_results():
    return [lscf(FREQ, noisy(seed), ORDERS, band=BAND) for seed in range(20)]


def test_selection_at_40_db_returns_exactly_the_true_poles(forty_db_results):
    f_true = F_N[IN_BAND]
    for seed, res in enumerate(forty_db_results):
        f = np.array([p.frequency_hz for p in res.poles])
        assert f.size == 5, f"seed {seed}: selected {np.round(f, 3)} Hz"
        # one-to-one within a quarter of the 1 % spacing of the close pair; measured worst
        # 8e-4 relative (the weak mode), 2e-5 for the others
        assert np.all(np.abs(f - f_true) / f_true < 2.5e-3), f"seed {seed}: {f}"


def test_selected_poles_at_40_db_accuracy_and_shapes(forty_db_results):
    for res in forty_db_results:
        p = res.poles
        f = np.array([q.frequency_hz for q in p])
        z = np.array([q.damping_ratio for q in p])
        # strong modes: frequency measured within 2.1e-5, damping within 0.2 %
        assert np.all(np.abs(f[[0, 1, 2, 3]] - F_N[[0, 1, 2, 3]]) / F_N[[0, 1, 2, 3]] < 1e-4)
        assert np.all(np.abs(z[[0, 1, 2, 3]] - ZETA[[0, 1, 2, 3]]) / ZETA[[0, 1, 2, 3]] < 0.01)
        # the weak mode's damping is biased high by the linearised estimator at 14 dB peak SNR
        # (measured up to +43 %): it is found, not measured well
        assert 0.5 * ZETA[4] < z[4] < 2.0 * ZETA[4]
        # mode shapes from the residue fit: measured 1 - MAC <= 1e-6 (strong), 2.4e-3 (weak)
        for k in range(5):
            assert mac(p[k].mode_shape, PSI[k]) >= 0.99
        assert all(q.frequency_std_hz >= 0 and q.damping_ratio_std >= 0 for q in p)
        assert all(q.n_stable_orders >= 0.5 * len(ORDERS) for q in p)


@pytest.mark.parametrize("half_width_hz", [0.1, 1.0], ids=["1-bin", "10-bin"])
def test_model_support_adds_nothing_where_the_model_is_wrong(forty_db_results, half_width_hz):
    # Negative control of the model's support: the true modes' rows (1 Hz either side: the
    # weak mode's selected frequency is up to 0.11 Hz off at 40 dB) and fake model modes at
    # 60, 100 and 160 Hz (no mode there), intervals one and ten 0.1 Hz bins either side; at
    # 40 dB over 20 seeds the selection stays exactly the five true poles. Measured: the
    # diagram has poles in the fake intervals, their term peaking at at most 0.029 |H| (1 bin)
    # and 0.037 |H| (10 bins), against the threshold 1.
    fake = np.array([60.0, 100.0, 160.0])
    expected = np.vstack([np.column_stack([F_N[IN_BAND], F_N[IN_BAND] - 1, F_N[IN_BAND] + 1]),
                          np.column_stack([fake, fake - half_width_hz, fake + half_width_hz])])
    candidates = 0
    for seed, res in enumerate(forty_db_results):
        picked = select_poles(res.diagram, expected_hz=expected, model_support=1.0)
        assert [p.frequency_hz for p in picked] == [p.frequency_hz for p in res.poles], seed
        assert [p.model_mode for p in picked] == [1, 2, 3, 4, 5], seed
        assert all(p.support == "data" for p in picked)
        # accepting any candidate puts poles in the fake intervals: the control is not empty
        loose = select_poles(res.diagram, expected_hz=expected, model_support=1e-9)
        candidates += sum(p.support == "model" and p.model_mode >= 6 for p in loose)
    assert candidates >= 10, candidates      # measured 18 (1 bin) and 60 (10 bins)


def test_model_support_selects_a_predicted_mode_the_count_misses():
    # The weak 135 Hz mode with a count of 95 % of the orders is not a cluster (it needs the
    # upper orders); with its model row and model_support it is selected by the model, at
    # the true frequency (noise-free), and reported so; without the row it stays missing.
    d = lscf_diagram(FREQ, H, ORDERS, band=BAND)
    expected = np.column_stack([F_N[IN_BAND], F_N[IN_BAND] - 0.5, F_N[IN_BAND] + 0.5])
    strict = select_poles(d, min_fraction=0.95, expected_hz=expected)
    missing = set(range(1, 6)) - {p.model_mode for p in strict}
    assert missing, "the count no longer misses a mode: pick a stricter fraction"
    picked = select_poles(d, min_fraction=0.95, expected_hz=expected, model_support=0.1)
    assert sorted(p.model_mode for p in picked) == [1, 2, 3, 4, 5]
    for p in picked:
        assert p.support == ("model" if p.model_mode in missing else "data")
        # noise-free: the median of the interval's poles is the true pole to 1e-6
        assert p.frequency_hz == pytest.approx(F_N[p.model_mode - 1], rel=1e-6)
    assert picked[0].to_dataframe()["support"].iloc[0] in ("data", "model")


def test_requiring_damping_loses_the_weak_mode():
    # the documented reason for the default require=("frequency", "vector"): can fail if the
    # estimator's damping became stable enough, which would be good news
    d = lscf_diagram(FREQ, noisy(0), ORDERS, band=BAND)
    strict = select_poles(d, require=("frequency", "damping", "vector"))
    assert not any(abs(p.frequency_hz - 135.0) < 1.0 for p in strict)
    assert len(select_poles(d)) == 5


def test_two_close_modes_are_not_merged_with_a_wide_cut(noise_free_diagram):
    # one pole per order per cluster: even a 5 % cut keeps 80 and 80.8 Hz apart
    f = [p.frequency_hz for p in select_poles(noise_free_diagram, cluster_distance=0.05)]
    assert sum(abs(x - 80.4) < 1.0 for x in f) == 2


def test_expected_modes_found_and_not_found():
    # model modes are numbered from 1 (row model_mode - 1 of expected_hz)
    expected = np.array([[40.5, 39.0, 42.0],       # mode 1: found (40 Hz)
                         [60.0, 58.0, 62.0],       # mode 2: no mode there -> not found
                         [81.0, 79.5, 82.5],       # mode 3: holds both 80 and 80.8 Hz
                         [121.0, 118.0, 124.0],    # mode 4: found
                         [300.0, 290.0, 310.0]])   # mode 5: outside the band: neither
    res = lscf(FREQ, H, ORDERS, band=BAND, expected_hz=expected)
    assert [p.model_mode for p in res.poles] == [1, 3, 3, 4, None]
    assert res.not_found == (2,)
    table = res.to_dataframe()
    assert list(table["kind"]) == ["selected"] * 5 + ["not found"]
    assert table["model_mode"].tolist()[:4] == [1, 3, 3, 4]
    assert table["model_mode"].iloc[-1] == 2
    assert table["model_frequency_hz"].tolist()[:4] == [40.5, 81.0, 81.0, 121.0]
    assert table["model_frequency_hz"].iloc[-1] == 60.0
    long = res.to_long_dataframe()
    assert long.loc[long["kind"] == "selected", "model_mode"].tolist()[:4] == [1, 3, 3, 4]


def test_single_output_default_rule():
    # one output, one input: no vector, so frequency alone selects. Noise-free, all five modes
    # come out; at 40 dB one channel resolves the 1 % pair only roughly (measured over 20
    # seeds: one or two poles within 0.2 Hz of 80-80.8 Hz) and not the weak mode, but the
    # strong isolated modes come out to 5e-5 and every selected pole is near a true one
    res = lscf(FREQ, H[:, :1, :1], ORDERS, band=BAND)
    assert relative_error([p.pole for p in res.poles], true_poles()[IN_BAND]) < 1e-6
    res = lscf(FREQ, noisy(3, frf=H[:, :1, :1]), ORDERS, band=BAND)
    f = np.array([p.frequency_hz for p in res.poles])
    assert np.any(np.abs(f - 40.0) < 2e-3) and np.any(np.abs(f - 120.0) < 6e-3)
    assert all(np.min(np.abs(F_N[IN_BAND] - x) / F_N[IN_BAND]) < 0.01 for x in f)


def test_no_spurious_pole_at_30_db_over_20_seeds():
    # at 30 dB the weak mode is at the noise (4 dB peak SNR) and may be missed; nothing that is
    # not a true pole may be selected (measured: none over 20 seeds)
    for seed in range(20):
        res = lscf(FREQ, noisy(seed, 30.0), ORDERS, band=BAND)
        for p in res.poles:
            assert np.min(np.abs(F_N[IN_BAND] - p.frequency_hz) / F_N[IN_BAND]) < 5e-3


# --- result objects ----------------------------------------------------------------------

def test_diagram_table_and_plot(tmp_path):
    res = lscf(FREQ, noisy(1), range(10, 31, 4), band=BAND, coherence=np.full(FREQ.size, 0.9),
               expected_hz=[[40.0, 39.0, 41.0], [135.0, 130.0, 140.0]])
    table = res.diagram.to_dataframe()
    assert list(table.columns) == ["order", "frequency_hz", "damping_ratio", "mac_previous",
                                   "stable_frequency", "stable_damping", "stable_vector",
                                   "stable"]
    assert len(table) == res.diagram.order.size
    path = tmp_path / "diagram.csv"
    table.to_csv(path, index=False)
    assert path.read_text().startswith("order,frequency_hz")
    ax = res.plot()
    labels = ax.get_legend_handles_labels()[1]
    assert "selected" in labels and "model" in labels
    assert ax.get_xlim() == BAND
    ax.figure.savefig(tmp_path / "diagram.png")
    assert (tmp_path / "diagram.png").stat().st_size > 10_000


def test_plot_on_given_axes():
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    d = lscf_diagram(FREQ, H, range(10, 15, 2), band=BAND)
    assert d.plot(ax) is ax


def test_examples_in_docstrings():
    assert doctest.testmod(lscf_module).failed == 0


# --- refusals ----------------------------------------------------------------------------

# A bad argument value (order, tolerances) is a ParameterError, as everywhere in flexarm; data
# the method cannot use (shapes, bands, too few bins) an IdentificationError.
@pytest.mark.parametrize(("call", "message"), [
    (lambda: lscf_poles(FREQ, H[:-1], 10), r"frf: shape .* is not \(n_freq=2501"),
    (lambda: lscf_poles(FREQ[::-1], H, 10), r"frequency_hz: .* not strictly increasing"),
    (lambda: lscf_poles(FREQ, H, 40, band=(20, 21)), r"band 20-21 Hz: .* too few"),
    (lambda: lscf_poles(FREQ, H, 10, band=(50, 20)), r"band: .* low < high"),
    (lambda: lscf_poles(FREQ, H, 10, weights=np.ones(3)), r"weights: shape \(3,\)"),
    (lambda: lscf_diagram(FREQ, H, [], band=BAND), r"orders: no model order"),
    (lambda: lscf(FREQ, H, [10, 12], band=BAND, require=("stable",)),
     r"require: 'stable' is not one of"),
    (lambda: lscf(FREQ, H, [10, 12], band=BAND, expected_hz=[[50, 60, 70]]),
     r"expected_hz: row 0 is not low <= frequency <= high"),
])
def test_refusals(call, message):
    with pytest.raises(IdentificationError, match=message):
        call()


@pytest.mark.parametrize(("call", "message"), [
    (lambda: lscf_poles(FREQ, H, 0), r"order = 0: must be a whole number >= 1"),
    (lambda: lscf_diagram(FREQ, H, [10], f_tol=-1), r"f_tol = -1: must be positive"),
    (lambda: lscf_diagram(FREQ, H, [10], band=BAND, mac_tol=1.5),
     r"mac_tol = 1\.5: must lie in \[0, 1\]"),
    (lambda: lscf(FREQ, H, [10], band=BAND, expected_hz=[40, 39, 41], model_support=0),
     r"model_support = 0: must be positive"),
], ids=["zero-order", "negative-f-tol", "mac-tol-above-1", "zero-model-support"])
def test_bad_argument_values_are_parameter_errors(call, message):
    with pytest.raises(ParameterError, match=message):
        call()


def test_zero_hz_and_non_finite_bins_are_skipped():
    # H1 of a measured record is not finite at 0 Hz; that bin is dropped, not an error
    h = H.copy()
    h[0] = np.nan
    est = lscf_poles(FREQ, h, 20)
    assert relative_error([est.pole[np.argmin(np.abs(est.pole - s))] for s in true_poles()[:5]],
                          true_poles()[:5]) < 1e-6


def test_zero_weight_removes_corrupted_bins():
    # bins 150-160 Hz replaced by random garbage: with weight 0 there the fit sees only clean
    # bins and the poles are as good as on clean data (measured 2.2e-10 at order 20, clean
    # 7e-10); with weight 1 they are not (measured 2.5e-5)
    h = H.copy()
    bad = (FREQ >= 150) & (FREQ <= 160)
    rng = np.random.default_rng(7)
    h[bad] = rng.standard_normal(h[bad].shape) * np.abs(H).max()
    weights = np.where(bad, 0.0, 1.0)
    s_true = true_poles()[IN_BAND]

    def worst(est):
        return relative_error([est.pole[np.argmin(np.abs(est.pole - s))] for s in s_true], s_true)

    assert worst(lscf_poles(FREQ, h, 20, band=BAND, weights=weights)) < 1e-8
    assert worst(lscf_poles(FREQ, h, 20, band=BAND)) > 1e-6


# --- weighting, tolerance floor, tables ---------------------------------------------------

def test_coherence_weights_are_the_inverse_h1_deviation():
    # var(H1) = |H|^2 (1 - g) / (2 n_d g) (Bendat & Piersol 9.90): the weight times
    # std(H1) is the constant 1 / sqrt(2 n_d) at every bin, whatever |H| and g
    h = np.array([2.0, 0.5j, 10 + 10j])
    g = np.array([0.9, 0.2, 0.99])
    n_d = 50
    std = np.abs(h) * np.sqrt((1 - g) / (2 * n_d * g))
    w = lscf_module.coherence_weights(h, g)[:, 0]
    assert w * std == pytest.approx(np.full(3, 1 / np.sqrt(2 * n_d)), rel=1e-12)


def test_coherence_weighting_and_a_half_bin_floor():
    coherence = np.full(FREQ.size, 0.9)
    d = lscf_diagram(FREQ, noisy(0), range(10, 21, 2), band=BAND, coherence=coherence,
                      weights="coherence")
    assert np.allclose(d.weights, lscf_module.coherence_weights(noisy(0), coherence))
    assert d.f_tol_hz == pytest.approx(0.05)     # half the 0.1 Hz bin


def test_tables_of_the_result_types():
    est = lscf_poles(FREQ, H, 20, band=BAND)
    assert len(est.to_dataframe()) == est.pole.size
    fit = modal_residues(FREQ, H, true_poles()[IN_BAND], band=BAND)
    table = fit.to_dataframe()
    assert len(table) == 5 * 3 * 2
    assert sorted(set(table["mode"])) == [1, 2, 3, 4, 5]     # numbered from 1
    assert table.loc[table["mode"] == 2, "frequency_hz"].iloc[0] == pytest.approx(F_N[1])
    shapes = ModeShapes.from_poles(fit.pole, fit.mode_shape).to_dataframe()
    assert sorted(set(shapes["mode"])) == [1, 2, 3, 4, 5]
    assert shapes.loc[shapes["mode"] == 5, "frequency_hz"].iloc[0] == pytest.approx(F_N[4])
    assert table["frequency_hz"].iloc[0] == pytest.approx(F_N[0])
    picked = select_poles(lscf_diagram(FREQ, H, ORDERS, band=BAND))
    assert picked[0].to_dataframe()["frequency_hz"].iloc[0] == pytest.approx(F_N[0], rel=1e-6)


def test_coherence_weighting_needs_a_coherence():
    with pytest.raises(IdentificationError, match="weights"):
        lscf_diagram(FREQ, H, [10], band=BAND, weights="coherence")


def test_modal_frf_is_the_transfer_function_of_its_poles():
    """modal_frf against scipy.signal.freqs of the same modes written as one rational
    function: r / (s - p) + conj(r) / (s - conj(p)) = (2 Re(r) s - 2 Re(r conj(p))) /
    (s^2 - 2 Re(p) s + |p|^2), summed over the modes (agreement to 1e-12 relative: rounding)."""
    from scipy import signal

    from flexarm.identify.shapes import continuous_pole, modal_frf

    f = np.linspace(1.0, 30.0, 600)
    poles = np.array([continuous_pole(8.0, 0.02), continuous_pole(21.0, 0.05)])
    residues = np.array([1.5 - 0.5j, -2.0 + 1.0j])
    expected = np.zeros(f.size, complex)
    for p, r in zip(poles, residues, strict=True):
        b = [2 * r.real, -2 * (r * np.conj(p)).real]
        a = [1.0, -2 * p.real, abs(p) ** 2]
        expected += signal.freqs(b, a, worN=2 * np.pi * f)[1]
    h = modal_frf(f, poles, residues)
    assert h.shape == f.shape
    assert np.max(np.abs(h - expected) / np.abs(expected)) < 1e-12
    matrix = modal_frf(f, poles, residues[:, None, None] * np.array([[[1.0], [-2.0]]]))
    assert matrix.shape == (f.size, 2, 1)
    assert np.allclose(matrix[:, 1, 0], -2 * h, rtol=1e-12, atol=0)
    assert continuous_pole(8.0, 0.02) == pytest.approx(
        2 * np.pi * 8.0 * (-0.02 + 1j * np.sqrt(1 - 0.02 ** 2)), rel=1e-15)


def test_fit_start_excludes_intervals_and_takes_another_estimates_coherence():
    from types import SimpleNamespace

    from flexarm.identify.stabilisation import fit_start

    h = closed_form_frf(FREQ)[:, :1, :1]
    result = lscf(FREQ, h, ORDERS, band=BAND)
    picked = [round(p.frequency_hz, 1) for p in fit_start(result)]
    assert picked[0] == 40.0 and 120.0 in picked
    kept = fit_start(result, exclude=[(39.0, 41.0), (119.0, 121.0)])
    assert [round(p.frequency_hz, 1) for p in kept] == [x for x in picked
                                                        if x not in (40.0, 120.0)]
    grid = np.arange(0.0, 200.0, 0.5)           # another estimate: coherence = f / 1000
    starts = fit_start(result, coherence_of=SimpleNamespace(frequency_hz=grid,
                                                            coherence=grid / 1000))
    for p in starts:
        nearest = grid[np.argmin(np.abs(grid - p.frequency_hz))]
        assert p.coherence == pytest.approx(nearest / 1000, abs=1e-15)
        assert abs(p.coherence - p.frequency_hz / 1000) <= 0.25 / 1000
