"""Parameters of an arm of N >= 1 flexible links, each with its servo motor.

A parameter file of an N-link arm states ``links = N`` at its top and one section per link
and per motor, ``[link1]`` ... ``[linkN]`` and ``[motor1]`` ... ``[motorN]``, with the keys of
``flexarm/data/table2.toml``. Link j's root is driven by motor j: joint 1 is the shoulder
(its hub on the ground), joint j >= 2 sits at the tip body of link j - 1 (docs/model.md,
"N links").

* ``links = 2`` (or no ``links`` key): the two-link arm of Table 2, overridden key by key by
  the file, exactly as :func:`flexarm.parameters.load_parameters` reads it.
* ``links = N`` with N != 2: Table 2 describes no such arm, so nothing is taken from it;
  every section is required in full, and a refusal names each missing key.

Examples
--------
>>> from flexarm.chain_parameters import ChainParameters
>>> from flexarm import default_parameters
>>> chain = ChainParameters.from_arm(default_parameters())
>>> chain.n_links, chain.link(2).length, round(chain.total_length, 3)
(2, 0.54, 1.04)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexarm.errors import ParameterError
from flexarm.parameters import (
    _LINK_RULES,
    _MOTOR_RULES,
    ArmParameters,
    Link,
    Motor,
    _checked,
    _read_parameter_file,
    load_parameters,
)

__all__ = ["MAX_LINKS", "ChainParameters", "load_chain_parameters"]

#: Largest number of links a parameter file may state. Why: the exact solver's matrix has at
#: most 3 N rows and its cost grows linearly in N; 20 links is beyond any arm of the labs this
#: serves, and a bound keeps a mistyped ``links = 10000`` from starting a long job.
MAX_LINKS = 20


@dataclass(frozen=True)
class ChainParameters:
    """The parameter set of an N-link arm: its links and their joint motors, root first.

    Attributes
    ----------
    links : tuple of Link
        Link 1 (on the shoulder) to link N (carrying the payload as its tip body).
    motors : tuple of Motor
        Motor j drives joint j, at link j's root.
    source : str
        Name used in error messages (the file name).
    """

    links: tuple[Link, ...]
    motors: tuple[Motor, ...]
    source: str = dataclasses.field(default="parameters", compare=False)

    def __post_init__(self) -> None:
        if not 1 <= len(self.links) <= MAX_LINKS:
            raise ParameterError(f"{self.source}: links = {len(self.links)}: must lie in "
                                 f"[1, {MAX_LINKS}]")
        if len(self.motors) != len(self.links):
            raise ParameterError(f"{self.source}: {len(self.links)} links but "
                                 f"{len(self.motors)} motors: one motor per joint")
        for j, (lk, mo) in enumerate(zip(self.links, self.motors), start=1):
            for key, rule in _LINK_RULES.items():
                _checked(self.source, f"link{j}.{key}", getattr(lk, key), rule)
            for key, rule in _MOTOR_RULES.items():
                _checked(self.source, f"motor{j}.{key}", getattr(mo, key), rule)

    @property
    def n_links(self) -> int:
        """N, the number of links."""
        return len(self.links)

    @property
    def total_length(self) -> float:
        """L = L1 + ... + LN, the reference length of lambda (eq. 23 of the paper) [m]."""
        return sum(lk.length for lk in self.links)

    def link(self, number: int) -> Link:
        """Link ``number`` (1 to N)."""
        return self.links[self._index("link", number)]

    def motor(self, number: int) -> Motor:
        """Motor ``number`` (1 to N), at joint ``number``."""
        return self.motors[self._index("motor", number)]

    def _index(self, kind: str, number: int) -> int:
        if isinstance(number, bool) or not isinstance(number, int) or not (
                1 <= number <= self.n_links):
            raise ParameterError(f"{self.source}: {kind} {number!r}: must be an integer in "
                                 f"[1, {self.n_links}]")
        return number - 1

    def to_dict(self) -> dict[str, Any]:
        """The parameters in the layout of a parameter file (``links`` and the sections)."""
        out: dict[str, Any] = {"links": self.n_links}
        for j, (lk, mo) in enumerate(zip(self.links, self.motors), start=1):
            out[f"link{j}"] = dataclasses.asdict(lk)
            out[f"motor{j}"] = dataclasses.asdict(mo)
        return out

    def replace_link(self, number: int, **changes: float) -> ChainParameters:
        """A copy with some keys of link ``number`` changed (validated as on loading)."""
        links = list(self.links)
        links[self._index("link", number)] = dataclasses.replace(self.link(number), **changes)
        return ChainParameters(tuple(links), self.motors, source=self.source)

    @classmethod
    def from_arm(cls, params: ArmParameters) -> ChainParameters:
        """The two-link arm of :class:`flexarm.parameters.ArmParameters` as a chain."""
        return cls((params.link1, params.link2), (params.motor1, params.motor2),
                   source=params.source)

    def to_arm(self) -> ArmParameters:
        """The two-link :class:`~flexarm.parameters.ArmParameters` (N = 2 only)."""
        if self.n_links != 2:
            raise ParameterError(f"{self.source}: links = {self.n_links}: the two-link model "
                                 "needs links = 2")
        return ArmParameters(self.links[0], self.links[1], self.motors[0], self.motors[1],
                             source=self.source)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *,
                     source: str = "parameters") -> ChainParameters:
        """Build from a parameter file's mapping with ``links = N`` (N != 2: every key given).

        Raises
        ------
        ParameterError
            A bad ``links``, an unknown section or key, missing keys (all of them named in
            one line), or a value out of range.
        """
        n = _link_count(mapping, source)
        if n == 2:
            rest = {k: v for k, v in mapping.items() if k != "links"}
            base = load_parameters()
            return cls.from_arm(ArmParameters.from_mapping(rest, source=source, base=base))
        expected = {f"{kind}{j}": rules for j in range(1, n + 1)
                    for kind, rules in (("link", _LINK_RULES), ("motor", _MOTOR_RULES))}
        for section, values in mapping.items():
            if section == "links":
                continue
            if section not in expected:
                raise ParameterError(f"{source}: [{section}]: unknown section for links = {n} "
                                     f"(expected link1..link{n}, motor1..motor{n})")
            if not isinstance(values, Mapping):
                raise ParameterError(f"{source}: {section}: expected a table of keys")
            for key in values:
                if key not in expected[section]:
                    raise ParameterError(f"{source}: {section}.{key}: unknown parameter")
        missing = [f"{section}.{key}" for section, rules in expected.items()
                   for key in rules if key not in mapping.get(section, {})]
        if missing:
            raise ParameterError(
                f"{source}: links = {n}: every section is needed in full (Table 2 describes "
                f"a two-link arm only); missing: {', '.join(missing)}")
        values = {section: {key: _checked(source, f"{section}.{key}", mapping[section][key],
                                          rule) for key, rule in rules.items()}
                  for section, rules in expected.items()}
        links = tuple(Link(**values[f"link{j}"]) for j in range(1, n + 1))
        motors = tuple(Motor(**values[f"motor{j}"]) for j in range(1, n + 1))
        return cls(links, motors, source=source)


def _link_count(mapping: Mapping[str, Any], source: str) -> int:
    n = mapping.get("links", 2)
    if isinstance(n, bool) or not isinstance(n, int):
        raise ParameterError(f"{source}: links = {n!r}: must be an integer number of links")
    if not 1 <= n <= MAX_LINKS:
        raise ParameterError(f"{source}: links = {n}: must lie in [1, {MAX_LINKS}]")
    return n


def load_chain_parameters(path: str | Path | None = None) -> ChainParameters:
    """The N-link arm of the parameter file at ``path`` (Table 2's two links without one).

    Parameters
    ----------
    path : str or Path, optional
        A TOML parameter file; ``links = N`` at its top (default 2).

    Returns
    -------
    ChainParameters

    Raises
    ------
    ParameterError
        The file cannot be read or is not valid TOML, or its contents are refused by
        :meth:`ChainParameters.from_mapping`; the message names the file and the key.

    Examples
    --------
    >>> load_chain_parameters().n_links  # no file: Table 2
    2
    """
    if path is None:
        return ChainParameters.from_arm(load_parameters())
    path = Path(path)
    data = _read_parameter_file(path)
    return ChainParameters.from_mapping(data, source=str(path))
