"""Shared fixtures: the example specs and their models (built once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fjm_verify import build_model, load_spec

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"


@pytest.fixture(scope="session")
def seed_spec():
    return load_spec(SPECS / "seed_2link.yaml")


@pytest.fixture(scope="session")
def seed_model(seed_spec):
    return build_model(seed_spec)


@pytest.fixture(scope="session")
def link_spec():
    return load_spec(SPECS / "single_link.yaml")


@pytest.fixture(scope="session")
def link_model(link_spec):
    return build_model(link_spec)
