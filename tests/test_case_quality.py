"""The quality bar of benchmarks/quality.py holds on every garment of the real cases.

The cases live in ../shared/cases (skipped when absent); the sample character is
scored with them. This is the regression guard for the bar, not its measurement:
benchmarks/quality.py prints the numbers.
"""

import argparse
import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _quality_module():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location("quality_benchmark", BENCHMARKS / "quality.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCHMARKS))


@pytest.fixture(scope="module")
def rows(shared_cases):
    quality = _quality_module()
    return quality, quality.run(argparse.Namespace(case=None, pictures=None, half=None, set=None))


#: The one garment that misses the bar (issue 13): an expected failure while that
#: issue is open, with the check it misses. Nothing else may fail, and the bar
#: must not be loosened for it.
EXPECTED_FAILURES = {
    "quaternius_knight_cloth /Root/Garments/Female_Knight_Legs": ["p99"],
}


def _failing(rows):
    quality, judged = rows
    assert len(judged) >= 33
    return {f"{r['case']} {r['garment']}": [k for k, v in r["verdict"].items() if v["ok"] is False]
            for r in judged if not quality.passes(r)}


def test_every_case_garment_clears_the_bar(rows):
    unexpected = {k: v for k, v in _failing(rows).items() if k not in EXPECTED_FAILURES}
    assert unexpected == {}


@pytest.mark.xfail(strict=True, reason="issue 13: the knight's trousers miss the p99 check (0.58 against 0.557)")
def test_the_knight_garment_of_issue_13_clears_the_bar(rows):
    failing = _failing(rows)
    assert {k: failing[k] for k in EXPECTED_FAILURES if k in failing} == {}


def test_the_layered_dress_follows_the_body_and_beats_its_authors_there(rows):
    _, judged = rows
    dress, = [r for r in judged if r["case"] == "rpm_dress_heels" and r["garment"].endswith("Outfit_Top")]
    ours, author = dress["methods"]["ours"], dress["methods"]["author"]
    assert ours["follow"] <= 0.005 < author["follow"]
    assert ours["stretch_p999"] < author["stretch_p999"]
