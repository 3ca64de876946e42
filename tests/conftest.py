"""Shared fixtures: Table 2 and textbook simplifications of it."""

from __future__ import annotations

import os

# The tests solve many small dense problems; OpenBLAS's thread pool only slows those down on a
# 2-core machine (and badly when it is loaded). This is a speed setting, not a numerical one.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest

from flexarm import ArmParameters, default_parameters

BARE = {f"{link}__{key}": 0.0 for link in ("link1", "link2")
        for key in ("hub_inertia", "tip_mass", "tip_inertia", "hub_offset", "tip_offset")}


def uniform_beam(params: ArmParameters | None = None) -> ArmParameters:
    """Two identical bare links: one uniform beam of length 2 L1 (every body and offset 0)."""
    p = params or default_parameters()
    l1 = p.link1
    return p.replace(**BARE, link2__length=l1.length, link2__beam_mass=l1.beam_mass,
                     link2__flexural_rigidity=l1.flexural_rigidity)


@pytest.fixture(scope="session")
def table2() -> ArmParameters:
    return default_parameters()


@pytest.fixture(scope="session")
def uniform() -> ArmParameters:
    return uniform_beam()
