"""``flexarm identify LOG --params FILE`` where FILE is an arm of N != 2 links.

The two-link comparison stays in :mod:`flexarm.cli.identify`; with an N-link parameter file
the identified resonances are set beside the N-link closed loop
(:func:`flexarm.compare.chain.compare_chain_identification`) at the joint angles and gains of
the log header (``joint_angles_deg``, ``kps_v_per_rad``, ``n_modes``, ``damping_ratio``, as
``flexarm simulate`` writes them for an N-link arm), ``--kp`` replacing a single link's gain.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from flexarm.chain_parameters import load_chain_parameters
from flexarm.errors import ParameterError


def is_chain_file(path: str | None) -> bool:
    """True for a parameter file of N != 2 links."""
    return path is not None and load_chain_parameters(path).n_links != 2


def _numbers(value: object, key: str, count: int, where: str) -> list[float]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        values = [float(value)]
    else:
        try:
            values = [float(t) for t in str(value).split(",")]
        except ValueError:
            raise ParameterError(f"{where}: header {key}: {value!r} is not a list of "
                                 "numbers") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{where}: header {key}: {count} finite numbers expected, "
                             f"got {value!r}")
    return values


def chain_comparison(identification, params_file: str, kp: object,
                     metadata: Mapping[str, object], where: str) -> dict:
    """The comparison's JSON layout (:meth:`flexarm.compare.Comparison.to_dict`)."""
    from flexarm.compare.chain import compare_chain_identification

    params = load_chain_parameters(params_file)
    n = params.n_links
    if metadata.get("links", n) != n:
        raise ParameterError(f"{where}: header links = {metadata.get('links')!r}, but "
                             f"{params_file} has {n}")
    if n == 1 and isinstance(kp, int | float) and not isinstance(kp, bool):
        gains = [float(kp)]
    elif "kps_v_per_rad" in metadata:
        gains = _numbers(metadata["kps_v_per_rad"], "kps_v_per_rad", n, where)
    else:
        raise ParameterError(f"{where}: the header states no kps_v_per_rad for the {n}-link "
                             f"arm of {params_file}" + ("; give --kp" if n == 1 else ""))
    angles: list[float] = []
    if n > 1:
        if "joint_angles_deg" not in metadata:
            raise ParameterError(f"{where}: the header states no joint_angles_deg for the "
                                 f"{n}-link arm of {params_file}")
        angles = _numbers(metadata["joint_angles_deg"], "joint_angles_deg", n - 1, where)
    n_modes = metadata.get("n_modes")
    zeta = metadata.get("damping_ratio", 0.0)
    result = compare_chain_identification(
        identification, params, np.radians(angles), gains,
        n_model_modes=n_modes if isinstance(n_modes, int) and n_modes >= n else None,
        damping_ratio=float(zeta) if isinstance(zeta, int | float) else 0.0,
        metadata=metadata)
    return result.to_dict()
