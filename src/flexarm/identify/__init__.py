"""Identification of resonances from records: FRF estimates, peaks, the modal fit, exports.

The virtual experiment of [1]_ (section 4.2) reads the first resonances of the
voltage-to-tip-acceleration FRF off an H1 estimate at 0.049 or 0.098 Hz resolution. This
subpackage does that and more, one module per job:

* :mod:`~flexarm.identify.spectra`: the one FRF type (:class:`FRF`; the Welch estimate of
  one channel, H1 or H2, is its 1x1 case, the FRF matrix of several channels the general
  one), coherence, the DFT of a whole record, the default band;
* :mod:`~flexarm.identify.peaks`: peak picking on the estimate;
* :mod:`~flexarm.identify.modalfit`: the whole-record modal fit with 95% intervals;
* :mod:`~flexarm.identify.lscf`: the p-LSCF estimator over model orders; the poles common to
  several channels and their shapes (:func:`fit_mode_shapes`);
* :mod:`~flexarm.identify.stabilisation`: the stabilisation diagram, the automatic selection of
  poles and the starts of the modal fit, shared by p-LSCF and :mod:`~flexarm.identify.ssi`;
* :mod:`~flexarm.identify.shapes`: mode shapes, their residue fit with the poles fixed (LSFD),
  the MAC;
* :mod:`~flexarm.identify.pipeline`: the three in one call, from arrays or from a log;
* :mod:`~flexarm.identify.campaign`: what ``flexarm identify`` runs on records, in one call
  (impact preprocessing, FRF, poles, fit, shapes at the sensors);
* :mod:`~flexarm.identify.frfinput`: the same on measured FRFs (a file of FRFs, no record);
* :mod:`~flexarm.identify.exports`: CSV and UFF 58 files;
* :mod:`~flexarm.identify.figures`: the FRF figure.

Its core takes numpy arrays and channel metadata and knows nothing of the arm or of the
simulator; :mod:`flexarm.compare` sets its results beside the arm model.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
"""

from __future__ import annotations

from flexarm._lazy import callable_module
from flexarm.identify.campaign import Campaign, ImpactTest, identify_campaign
from flexarm.identify.frfinput import (
    FRFIdentification,
    fit_modes_frf,
    identify_frf,
    pick_peaks_frf,
)
from flexarm.identify.lscf import fit_mode_shapes
from flexarm.identify.modalfit import ModalFitResult, fit_modes
from flexarm.identify.peaks import PassedOver, Peak, PeakSearch, pick_peaks, search_peaks
from flexarm.identify.pipeline import (
    Identification,
    LSCFOptions,
    SSIOptions,
    anti_alias_from_metadata,
    identify,
    identify_log,
    identify_records,
    identify_two_inputs,
)
from flexarm.identify.shapes import ModeShapes, mac
from flexarm.identify.spectra import (
    FRF,
    SISO,
    RecordSpectrum,
    default_band,
    default_nperseg,
    frf_estimate,
    frf_estimate_records,
    frf_matrix,
    frf_matrix_records,
    nperseg_for_resolution,
    record_spectra,
    record_spectrum,
    zero_coherence_level,
)

__all__ = [
    "FRF",
    "SISO",
    "Campaign",
    "FRFIdentification",
    "Identification",
    "ImpactTest",
    "LSCFOptions",
    "ModalFitResult",
    "ModeShapes",
    "PassedOver",
    "Peak",
    "PeakSearch",
    "RecordSpectrum",
    "SSIOptions",
    "anti_alias_from_metadata",
    "default_band",
    "default_nperseg",
    "fit_mode_shapes",
    "fit_modes",
    "fit_modes_frf",
    "frf_estimate",
    "frf_estimate_records",
    "frf_matrix",
    "frf_matrix_records",
    "identify",
    "identify_campaign",
    "identify_frf",
    "identify_log",
    "identify_records",
    "identify_two_inputs",
    "mac",
    "nperseg_for_resolution",
    "pick_peaks",
    "pick_peaks_frf",
    "record_spectra",
    "record_spectrum",
    "search_peaks",
    "zero_coherence_level",
]

callable_module(__name__, "identify")  # flexarm.identify(u, y, rate) on the front door
