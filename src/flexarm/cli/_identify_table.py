"""The identify command's table on stdout: the resonances, the fits, the comparison with the
model, the two-input peaks, the channels and the mode shapes at the sensors, from its JSON."""

from __future__ import annotations

from flexarm.formatting import format_interval, plural

__all__ = ["identify_table"]


def identify_table(payload: dict) -> str:
    """The table of a run, from its JSON payload (notes below it)."""
    n_seg = payload["n_averages"]
    lines = [f"{payload['source']}: {payload['estimator']} at {payload['resolution_hz']:.5g} Hz "
             f"(requested {payload['requested_resolution_hz']:g} Hz), "
             f"{plural(n_seg, 'segment')}"
             + (f" over {payload['n_records']} records" if payload["n_records"] > 1 else "")
             + f", n_averages = {payload['n_averages']}"]
    comparison = payload.get("comparison")
    labels = ([r["label"] for r in comparison["resonances"]] if comparison is not None
              else [f"#{i}" for i in range(1, len(payload["peaks"]) + 1)])
    head = "model mode" if comparison is not None else "resonance"
    start = "pole [Hz]" if payload.get("method") in ("lscf", "ssi") else "peak [Hz]"
    lines.append(f"{head:>10} {start:>10} {'coh':>6} {'fit f_n [Hz]':>13} "
                 f"{'95% CI [Hz]':>25} {'zeta':>8}")

    def number(value, fmt):
        return "-" if value is None else format(value, fmt)

    by_model = {p["frequency_hz"] for p in (payload.get("lscf") or {}).get("selected_poles", [])
                if p.get("support") == "model"}
    for label, p, f in zip(labels, payload["peaks"], payload["fit"] or
                           [None] * len(payload["peaks"]), strict=True):
        if f is None:
            fit_cells = f"{'-':>13} {'-':>25} {'-':>8}"
        else:
            lo, hi = f["ci95_hz"]
            interval = "[-, -]" if lo is None or hi is None else format_interval(lo, hi)
            fit_cells = (f"{number(f['frequency_hz'], '.6g'):>13} {interval:>25} "
                         f"{number(f['damping_ratio'], '.4f'):>8}")
        mark = "*" if p["frequency_hz"] in by_model else ""
        lines.append(f"{label:>10} {number(p['frequency_hz'], '.4f') + mark:>10} "
                     f"{number(p['coherence'], '.3f'):>6} {fit_cells}")
    if by_model:
        lines.append("* pole selected with the model's support: no cluster of the diagram "
                     "repeated over half the orders there (see the note)")
    if comparison is not None:
        kp, kp2 = comparison["kp_v_per_rad"], comparison.get("kp2_v_per_rad")
        lines.append(f"model at theta2 = {comparison['theta2_deg']:g} deg"
                     + ("" if kp is None else f", K_P = {kp:g} V/rad")
                     + ("" if kp2 is None else f", K_P2 = {kp2:g} V/rad")
                     + " (errors of the fit, in % and in bins of the estimate)")
        if comparison.get("closed_loop_model"):
            lines.append(f"  closed loop column: {comparison['closed_loop_model']}")
        lines.append(f"{'mode':>4} {'exact clamped':>14} {'closed loop':>12} {'fit':>12} "
                     f"{'vs exact':>22} {'vs closed loop':>24}")
        for m in comparison["modes"]:
            ve, vl = m["fit_vs_clamped"], m["fit_vs_closed_loop"]
            vs_exact = (f"{number(ve['percent'], '+.2f')} % "
                        f"({number(ve['bins'], '+.2f')} bins)")
            vs_loop = (f"{number(vl['percent'], '+.4f')} % "
                       f"({number(vl['bins'], '+.3f')} bins)")
            lines.append(
                f"{m['mode']:>4} {m['exact_clamped_hz']:>14.5f} "
                f"{number(m['closed_loop_hz'], '.5f'):>12} {number(m['fit_hz'], '.7g'):>12} "
                f"{vs_exact:>22} {vs_loop:>24}")
    two = payload.get("two_input")
    if two is not None:
        coh = two["multiple_coherence"]
        lines.append(f"two inputs ({two['estimator']}, {two['resolution_hz']:.5g} Hz, "
                     f"n_averages = {two['n_averages']}; multiple coherence in the band: min "
                     f"{number(coh['min'], '.3f')}, median {number(coh['median'], '.3f')})")
        for entry in two["inputs"]:
            cells = ", ".join(f"{p['frequency_hz']:.4f} Hz (|H| {p['magnitude']:.4g})"
                              for p in entry["peaks"]) or "none"
            lines.append(f"  {entry['input']}: peaks {cells}")
    lines += _channel_lines(payload)
    for note in payload.get("notes", []):
        lines.append(f"note: {note}")
    return "\n".join(lines)


def _channel_lines(payload: dict) -> list[str]:
    lines = []
    for c in payload.get("channels", []):
        where = ("" if c["position"] is None else
                 f", at link {c['position']['link']} x = {c['position']['x_m']:g} m "
                 f"({c['position_source']})")
        lines.append(f"channel {c['name']} ({c['role']}, {c['unit']}): read {c['read_as']}"
                     + (" [assumed]" if c["assumed"] else "") + where)
    shapes = payload.get("mode_shapes")
    if shapes is None:
        return lines
    matrix = shapes["frf_matrix"]
    lines.append(f"mode shapes at {shapes['n_outputs']} sensors (FRF matrix "
                 f"{matrix['resolution_hz']:.5g} Hz, n_averages = {matrix['n_averages']}; "
                 "common poles, a residue per channel; |shape| and phase [deg])")
    names = shapes["outputs"]
    lines.append(f"{'mode':>4} {'f_n [Hz]':>10} " + " ".join(f"{n[:18]:>18}" for n in names)
                 + f" {'MAC':>8} {'model [Hz]':>10}")
    for m in shapes["modes"]:
        cells = " ".join(f"{s['abs']:>8.4f} {s['phase_deg']:>+8.1f}" + " " for s in m["shape"])
        mac_cell = "-" if m["mac"] is None else f"{m['mac']:.5f}"
        model_cell = "-" if m["model_frequency_hz"] is None else f"{m['model_frequency_hz']:.5f}"
        lines.append(f"{m['mode']:>4} {m['frequency_hz']:>10.5f} {cells}{mac_cell:>8} "
                     f"{model_cell:>10}")
    return lines
