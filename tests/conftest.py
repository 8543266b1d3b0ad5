"""Shared pytest setup: make ``tests/`` importable and locate the shared cases."""

import sys
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:
    # Lets every test module ``import usdbuild`` whatever pytest's rootdir is.
    sys.path.insert(0, str(TESTS_DIR))

#: Real evaluation cases live next to the repository, not inside it.
SHARED_CASES = Path(__file__).resolve().parents[2] / "shared" / "cases"


@pytest.fixture(scope="session")
def shared_cases():
    """Directory of the shared evaluation cases; skips the test when absent."""
    if not SHARED_CASES.is_dir():
        pytest.skip(f"shared cases not found ({SHARED_CASES.name} next to the repository)")
    return SHARED_CASES
