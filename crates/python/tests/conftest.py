"""Shared paths for the Python tests (run from any folder)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
GEOSTAT_FIXTURES = ROOT / "crates" / "geostat" / "tests" / "fixtures"
DATASET = ROOT / "datasets" / "intel-lab"
EPISODES = Path(__file__).resolve().parent / "fixtures" / "episodes.json"


@pytest.fixture(scope="session")
def root():
    return ROOT
