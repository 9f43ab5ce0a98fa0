"""Shared fixtures: where the real data beside the checkout live."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT.parent / "shared" / "data" / "real"


@pytest.fixture
def real_map():
    """Path of a real OctoMap file, or a skip naming what is absent."""

    def get(name: str) -> Path:
        path = REAL / "octomap" / name
        if not path.is_file():
            pytest.skip(f"real data absent: {path}")
        return path

    return get
