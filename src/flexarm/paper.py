"""The figures of the paper [1] that are not Table 2: servo gains, resolutions and claims.

They live in ``flexarm/data/paper.toml`` (one place for each fact); this module reads that
file once and names each figure. Studies, the report and the CLI defaults take them from here
rather than typing them.

Examples
--------
>>> from flexarm import paper
>>> paper.SHOULDER_KP_V_PER_RAD, paper.ELBOW_KP_V_PER_RAD, paper.XI
(8.7, 43.9, 50.0)
>>> paper.RESOLUTIONS_HZ
(0.049, 0.098)

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
"""

from __future__ import annotations

import tomllib
from importlib import resources

__all__ = [
    "CLAIMS",
    "ELBOW_KP_V_PER_RAD",
    "RESOLUTIONS_HZ",
    "SHOULDER_KP_V_PER_RAD",
    "XI",
]

_DATA = tomllib.loads(
    resources.files("flexarm").joinpath("data/paper.toml").read_text(encoding="utf-8"))

#: xi = k L / EI the Appendix's gains were chosen for (Table 1, eq. A4) [-].
XI: float = float(_DATA["servo"]["xi"])
#: K_P of the shoulder servo (Appendix) [V/rad].
SHOULDER_KP_V_PER_RAD: float = float(_DATA["servo"]["shoulder_kp_v_per_rad"])
#: K_P of the elbow servo (Appendix) [V/rad].
ELBOW_KP_V_PER_RAD: float = float(_DATA["servo"]["elbow_kp_v_per_rad"])
#: The two FFT resolutions of the measured FRFs (section 4, Figure 3) [Hz].
RESOLUTIONS_HZ: tuple[float, ...] = tuple(float(r) for r in _DATA["measurement"]
                                          ["resolutions_hz"])
#: The text's conclusions the report compares with: ``mode2_fall_pct``,
#: ``variation_up_to_pct``, ``mode2_prediction_pct`` [%].
CLAIMS: dict[str, float] = {k: float(v) for k, v in _DATA["claims"].items()}
