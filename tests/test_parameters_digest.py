"""Tests of flexarm.parameters.parameters_digest: the digest a simulated log's header carries."""

from __future__ import annotations

import hashlib
import math

import pytest

from flexarm.parameters import ArmParameters, default_parameters, parameters_digest

# Table 2 as hand-written canonical JSON: sections and keys in sorted order, no spaces, each
# value the shortest decimal that reads back (Python's repr). Typed from data/table2.toml, not
# produced by the code under test.
_TABLE2_CANONICAL = (
    '{"link1":{"beam_mass":0.121,"flexural_rigidity":0.203,"hub_inertia":0.0204,'
    '"hub_offset":0.016,"length":0.5,"thickness":0.00061,"tip_inertia":0.0015,'
    '"tip_mass":0.61,"tip_offset":0.041,"width":0.051},'
    '"link2":{"beam_mass":0.129,"flexural_rigidity":0.193,"hub_inertia":0.0088,'
    '"hub_offset":0.037,"length":0.54,"thickness":0.0006,"tip_inertia":0.00013,'
    '"tip_mass":0.224,"tip_offset":0.02,"width":0.051},'
    '"motor1":{"armature_resistance":2.7,"back_emf_constant":0.0573,"gear_ratio":50.0,'
    '"rotor_inertia":0.0,"torque_constant":0.0596,"viscous_friction":7.5e-05},'
    '"motor2":{"armature_resistance":3.7,"back_emf_constant":0.0171,"gear_ratio":66.0,'
    '"rotor_inertia":0.0,"torque_constant":0.0171,"viscous_friction":7.5e-05}}'
)


def test_digest_of_table2_is_sha256_of_its_canonical_json():
    expected = hashlib.sha256(_TABLE2_CANONICAL.encode("utf-8")).hexdigest()
    assert parameters_digest(default_parameters()) == expected


def test_digest_ignores_source_and_key_order():
    base = default_parameters()
    mapping = base.to_dict()
    reordered = {s: dict(reversed(list(mapping[s].items()))) for s in reversed(list(mapping))}
    other = ArmParameters.from_mapping(reordered, source="somewhere-else.toml")
    assert parameters_digest(other) == parameters_digest(base)


def test_digest_sees_one_ulp():
    base = default_parameters()
    nudged = base.replace(link2__tip_mass=math.nextafter(base.link2.tip_mass, 1.0))
    assert parameters_digest(nudged) != parameters_digest(base)


@pytest.mark.parametrize("spelling", [0.224, 224e-3, 224 / 1000],
                         ids=["plain", "exponent", "ratio"])
def test_digest_is_the_same_for_equal_values_however_spelt(spelling):
    base = default_parameters()
    assert parameters_digest(base.replace(link2__tip_mass=spelling)) == parameters_digest(base)


def test_integer_value_digests_as_its_float():
    base = default_parameters()
    as_int = base.replace(motor1__gear_ratio=50)      # TOML "50" rather than "50.0"
    assert parameters_digest(as_int) == parameters_digest(base)
