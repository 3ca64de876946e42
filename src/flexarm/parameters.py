"""Physical parameters of the two-link arm and its servos (Table 2) and their validation.

The published parameter set lives in ``flexarm/data/table2.toml``; this module reads it, lets a
user's TOML file override it key by key, validates every value, and computes the dimensionless
groups of Table 1.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from flexarm import validation
from flexarm.errors import ParameterError
from flexarm.tools import MAX_PARAMETER_FILE_BYTES, check_input_file, note_input

__all__ = [
    "ArmParameters",
    "DimensionlessGroups",
    "Link",
    "Motor",
    "default_parameters",
    "load_parameters",
]

# The rule for each key: "positive" (> 0) or "nonnegative" (>= 0), checked by flexarm.validation.
# Both are also bounded by the range the numerics can take (_SMALLEST, _LARGEST below).
_LINK_RULES = {
    "length": "positive",
    "thickness": "positive",
    "width": "positive",
    "beam_mass": "positive",
    "flexural_rigidity": "positive",
    "hub_inertia": "nonnegative",
    "tip_mass": "nonnegative",
    "tip_inertia": "nonnegative",
    "hub_offset": "nonnegative",
    "tip_offset": "nonnegative",
}
_MOTOR_RULES = {
    "gear_ratio": "positive",
    "torque_constant": "positive",
    "back_emf_constant": "nonnegative",
    "armature_resistance": "positive",
    "viscous_friction": "nonnegative",
    "rotor_inertia": "nonnegative",
}
_SECTIONS = {"link1": _LINK_RULES, "link2": _LINK_RULES, "motor1": _MOTOR_RULES,
             "motor2": _MOTOR_RULES}

#: Physical bounds of every value in SI units. Why: the solvers form products of up to about
#: eight parameters (EI / (m L^4), m omega^2 L^4 / EI, inertia ratios, squared gear ratios);
#: with every factor in [1e-12, 1e12] those stay within 1e+-100, far inside the floating-point
#: range (1e+-308), so no intermediate overflows, underflows to 0 or divides by 0 (a length of
#: 5e-324 did: L^2 = 0). A positive value must lie in [_SMALLEST, _LARGEST]; a nonnegative
#: one is 0 or in that range too. Table 2 spans 1.3e-4 (I_t2) to 66 (N_g2).
_SMALLEST = 1e-12
_LARGEST = 1e12


@dataclass(frozen=True)
class Link:
    """One flexible link with the rigid bodies at its ends (Table 2, one column).

    Parameters
    ----------
    length : float
        Beam length L_l [m].
    thickness, width : float
        Beam cross-section [m]; informative, the model uses ``flexural_rigidity``.
    beam_mass : float
        Beam mass m_bl [kg]; the mass per length is ``beam_mass / length``.
    flexural_rigidity : float
        EI_l [N m^2].
    hub_inertia : float
        I_hl, rotary inertia of the hub at the link's root about its axis [kg m^2].
    tip_mass : float
        m_tl, lumped mass at the link's tip (elbow body for link 1, payload for link 2) [kg].
    tip_inertia : float
        I_tl, rotary inertia of that tip body about its own centre or axis [kg m^2].
    hub_offset : float
        o_hl, axial distance from the root axis to the beam's root [m].
    tip_offset : float
        o_tl, axial distance from the beam's tip to the tip body's axis or centre [m].
    """

    length: float
    thickness: float
    width: float
    beam_mass: float
    flexural_rigidity: float
    hub_inertia: float
    tip_mass: float
    tip_inertia: float
    hub_offset: float
    tip_offset: float

    @property
    def mass_per_length(self) -> float:
        """m_l = m_bl / L_l [kg/m]."""
        return self.beam_mass / self.length


@dataclass(frozen=True)
class Motor:
    """A geared DC servo motor (Appendix, eq. A1).

    Parameters
    ----------
    gear_ratio : float
        N_g [-].
    torque_constant : float
        K_m [N m/A].
    back_emf_constant : float
        K_b [V s/rad].
    armature_resistance : float
        R_a [ohm].
    viscous_friction : float
        c_v, joint viscous friction on the motor side [N m s/rad].
    rotor_inertia : float
        I_m, rotor inertia on the motor side [kg m^2]; it appears at the joint as I_m N_g^2.
    """

    gear_ratio: float
    torque_constant: float
    back_emf_constant: float
    armature_resistance: float
    viscous_friction: float
    rotor_inertia: float


@dataclass(frozen=True)
class DimensionlessGroups:
    """The ratios of Table 1 of [1] (with L = L1 + L2 and m_l = m_bl / L_l).

    Attributes
    ----------
    epsilon : tuple of float
        eps_l = I_hl / (m_l L^3), hub inertia ratio.
    eta_tip : tuple of float
        eta_l = m_tl / (m_l L), tip mass ratio.
    alpha : tuple of float
        alpha_l = (I_tl + m_tl o_tl^2) / (m_l L^3), tip rotary inertia ratio.
    z_hub, z_tip : tuple of float
        z_hl = o_hl / L and z_tl = o_tl / L, offset ratios.
    z_mb : float
        (m_b2 + m_t2) / (m_1 L), axial-inertia ratio of link 2 and payload.
    gamma : float
        Gamma = EI_2 / EI_1 (eq. 17).
    gamma_prime : float
        Gamma' = beta_2 / beta_1 = ((m_2 / EI_2) / (m_1 / EI_1))^(1/4) (eq. 18).
    eta : float
        eta = L1 / L, length fraction at the elbow.
    """

    epsilon: tuple[float, float]
    eta_tip: tuple[float, float]
    alpha: tuple[float, float]
    z_hub: tuple[float, float]
    z_tip: tuple[float, float]
    z_mb: float
    gamma: float
    gamma_prime: float
    eta: float


@dataclass(frozen=True)
class ArmParameters:
    """The complete parameter set of the arm: two links and two servo motors.

    Build it with :func:`load_parameters` (Table 2, optionally overridden by a TOML file) or
    :meth:`from_mapping`; every value is validated on construction.
    """

    link1: Link
    link2: Link
    motor1: Motor
    motor2: Motor
    source: str = dataclasses.field(default="parameters", compare=False)

    def __post_init__(self) -> None:
        for section, rules in _SECTIONS.items():
            obj = getattr(self, section)
            for key, rule in rules.items():
                _checked(self.source, f"{section}.{key}", getattr(obj, key), rule)

    @property
    def total_length(self) -> float:
        """L = L1 + L2, the reference length of Table 1 and eq. (23) [m]."""
        return self.link1.length + self.link2.length

    def link(self, number: int) -> Link:
        """Link 1 or 2."""
        return {1: self.link1, 2: self.link2}[number]

    def motor(self, number: int) -> Motor:
        """Motor 1 (shoulder) or 2 (elbow)."""
        return {1: self.motor1, 2: self.motor2}[number]

    def replace(self, **changes: Any) -> ArmParameters:
        """A copy with some values changed, named ``section__key`` or given as sections.

        Examples
        --------
        >>> p = default_parameters().replace(link2__tip_mass=0.0)
        """
        mapping = self.to_dict()
        for name, value in changes.items():
            section, sep, key = name.partition("__")
            if not sep:
                raise ParameterError(
                    f"{self.source}: {name}: give a change as section__key, e.g. link1__length")
            if section not in _SECTIONS or key not in _SECTIONS[section]:
                raise ParameterError(f"{self.source}: {section}.{key}: unknown parameter")
            mapping[section][key] = value
        return ArmParameters.from_mapping(mapping, source=self.source)

    def to_dict(self) -> dict[str, dict[str, float]]:
        """The parameters as nested plain dictionaries (TOML layout)."""
        return {s: dataclasses.asdict(getattr(self, s)) for s in _SECTIONS}

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *, source: str = "parameters",
                     base: ArmParameters | None = None) -> ArmParameters:
        """Build and validate from a TOML-shaped mapping.

        Parameters
        ----------
        mapping : mapping
            ``{"link1": {...}, "link2": {...}, "motor1": {...}, "motor2": {...}}``.
        source : str
            Name used in error messages (the file name).
        base : ArmParameters, optional
            Values for the keys that ``mapping`` leaves out. Without it every key is required.

        Raises
        ------
        ParameterError
            An unknown section or key, a missing key, or a value out of range; the message
            names ``source``, the key and the value.
        """
        merged: dict[str, dict[str, Any]] = base.to_dict() if base is not None else {}
        for section, values in mapping.items():
            if section not in _SECTIONS:
                raise ParameterError(
                    f"{source}: [{section}]: unknown section "
                    f"(expected one of {', '.join(_SECTIONS)})")
            if not isinstance(values, Mapping):
                raise ParameterError(f"{source}: {section}: expected a table of keys")
            target = merged.setdefault(section, {})
            for key, value in values.items():
                if key not in _SECTIONS[section]:
                    raise ParameterError(f"{source}: {section}.{key}: unknown parameter")
                target[key] = value
        built = {}
        for section, rules in _SECTIONS.items():
            values = merged.get(section, {})
            for key, rule in rules.items():
                if key not in values:
                    raise ParameterError(f"{source}: {section}.{key}: missing")
                values[key] = _checked(source, f"{section}.{key}", values[key], rule)
            kind = Link if rules is _LINK_RULES else Motor
            built[section] = kind(**{f.name: values[f.name] for f in fields(kind)})
        return cls(**built, source=source)

    def dimensionless(self) -> DimensionlessGroups:
        """The dimensionless groups of Table 1 (the stiffness ratio xi is in :mod:`servo`)."""
        big_l = self.total_length
        links = (self.link1, self.link2)
        m = [lk.mass_per_length for lk in links]
        return DimensionlessGroups(
            epsilon=tuple(lk.hub_inertia / (ml * big_l**3) for lk, ml in zip(links, m)),
            eta_tip=tuple(lk.tip_mass / (ml * big_l) for lk, ml in zip(links, m)),
            alpha=tuple((lk.tip_inertia + lk.tip_mass * lk.tip_offset**2) / (ml * big_l**3)
                        for lk, ml in zip(links, m)),
            z_hub=tuple(lk.hub_offset / big_l for lk in links),
            z_tip=tuple(lk.tip_offset / big_l for lk in links),
            z_mb=(self.link2.beam_mass + self.link2.tip_mass) / (m[0] * big_l),
            gamma=self.link2.flexural_rigidity / self.link1.flexural_rigidity,
            gamma_prime=((m[1] / self.link2.flexural_rigidity)
                         / (m[0] / self.link1.flexural_rigidity)) ** 0.25,
            eta=self.link1.length / big_l,
        )


def _checked(source: str, name: str, value: Any, rule: str) -> float:
    """The value of key ``name`` under its rule and the physical bounds, as a float."""
    check = validation.positive if rule == "positive" else validation.nonnegative
    out = check(name, value, where=source)
    if out != 0 and not _SMALLEST <= out <= _LARGEST:
        raise ParameterError(
            f"{source}: {name} = {out!r}: outside the range the solvers can take "
            f"[{_SMALLEST:g}, {_LARGEST:g}] (SI units)"
            + ("" if rule == "positive" else " or 0"))
    return out


def default_parameters() -> ArmParameters:
    """Table 2 of [1], read from the packaged ``table2.toml``.

    Examples
    --------
    >>> params = default_parameters()
    >>> params.link1.length, params.link1.tip_mass
    (0.5, 0.61)
    """
    text = resources.files("flexarm").joinpath("data/table2.toml").read_text(encoding="utf-8")
    return ArmParameters.from_mapping(tomllib.loads(text), source="table2.toml")


def load_parameters(path: str | Path | None = None) -> ArmParameters:
    """Table 2, overridden key by key by the TOML file at ``path`` (if given).

    Raises
    ------
    ParameterError
        The file is missing, is not valid TOML, or holds an unknown, misspelt or out-of-range
        key; the message names the file and the key.

    Examples
    --------
    >>> load_parameters() == default_parameters()  # no file: Table 2
    True
    """
    base = default_parameters()
    if path is None:
        return base
    path = Path(path)
    data = _read_parameter_file(path)
    return ArmParameters.from_mapping(_two_links(data, path), source=str(path), base=base)


def _read_parameter_file(path: Path) -> dict[str, Any]:
    """The TOML mapping of a parameter file, every failure one :class:`ParameterError` line.

    The file is noted as an input of the run and must be a regular file of at most
    ``MAX_PARAMETER_FILE_BYTES`` (a FIFO or ``/dev/zero`` is refused before it is opened).
    Shared by the two-link loader (:func:`load_parameters`) and the N-link one
    (:func:`flexarm.chain_parameters.load_chain_parameters`).
    """
    note_input(path)
    check_input_file(path, ParameterError, max_bytes=MAX_PARAMETER_FILE_BYTES)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ParameterError(f"{path}: is a folder, not a parameter file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses into nested arrays and inline tables
        raise ParameterError(f"{path}: not a parameter file: arrays or tables nested too "
                             "deeply") from None
    return data


def _two_links(data: dict[str, Any], path: Path) -> dict[str, Any]:
    """The file's sections without its ``links = 2``; another N is refused (two-link model)."""
    if "links" not in data:
        return data
    if data["links"] != 2 or isinstance(data["links"], bool):
        raise ParameterError(
            f"{path}: links = {data['links']!r}: this reads a two-link arm; an arm of other "
            "than 2 links is read by flexarm.chain_parameters.load_chain_parameters")
    return {key: value for key, value in data.items() if key != "links"}


def parameters_digest(params: ArmParameters) -> str:
    """SHA-256 of the parameter values: two equal parameter sets give the same digest.

    Parameters
    ----------
    params : ArmParameters
        The parameter set (its ``source`` name does not enter the digest).

    Returns
    -------
    str
        64 lower-case hex digits: SHA-256 of the canonical JSON of ``params.to_dict()``
        (keys sorted, no spaces, floats as ``repr``, UTF-8). A simulated log writes it in
        its header (``params_sha256``), so a reader can tell which parameters made it.

    Examples
    --------
    >>> parameters_digest(default_parameters()) == parameters_digest(default_parameters())
    True
    """
    # only this function needs them
    import hashlib
    import json

    values = {section: {key: float(value) for key, value in table.items()}
              for section, table in params.to_dict().items()}
    text = json.dumps(values, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
