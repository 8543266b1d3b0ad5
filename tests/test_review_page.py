"""The batch's review page (``--report-dir DIR/index.html``) in a real headless Chromium."""

import os
import shutil

import pytest

from browser import Browser, find_chromium
from test_batch import break_point, characters
from usd_skin_transfer.batch import runner
from usd_skin_transfer.cli import main

pytest.importorskip("matplotlib")
pytestmark = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed "
                                "(CI installs Debian's chromium package)")

#: Column of the page's table, by header.
TIME_COLUMN, STATUS_COLUMN, MATCHED_COLUMN = 5, 2, 3

_COLUMN = "Array.from(document.querySelectorAll('#rows tbody tr')).filter(r => !r.hidden)" \
          ".map(r => r.cells[{}].textContent)"
_IMAGES = "Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth])"


def _numbers(texts):
    return [float(t) for t in texts if t]


def test_review_page_loads_sorts_filters_and_shows_every_picture(tmp_path, monkeypatch):
    stages = characters(tmp_path / "in", 3)
    break_point(stages[2])
    review = tmp_path / "review"
    argv = ["batch", str(tmp_path / "in"), "--workers", "2", "--report-dir", str(review),
            "--quality", "--quiet"]
    assert main(argv) == 1
    page = review / "index.html"
    html = page.read_text()
    assert "<link rel=\"stylesheet\"" not in html and "<script src" not in html
    with Browser() as browser:
        browser.open(page.as_uri())
        assert browser.problems() == []
        images = browser.evaluate(_IMAGES)
        assert len(images) == 5      # 2 + 2 bound, and the computed garment of the failed stage
        assert all(complete and width > 0 for _, complete, width in images), images
        assert all(not src.startswith(("/", "file:")) for src, _, _ in images)
        assert len(browser.evaluate(_COLUMN.format(0))) == 6
        assert all(text.isdigit() for text in browser.evaluate(_COLUMN.format(MATCHED_COLUMN))[:4])
        assert browser.evaluate("Array.from(document.querySelectorAll('th')).map(h => h.textContent)") \
            == ["stage", "garment", "status", "matched", "inpainted", "time (s)",
                "tearingours / closest / plain / anchored", "stretchours / closest / plain / anchored",
                "picture", "reason"]

        browser.evaluate(f"document.querySelectorAll('th')[{TIME_COLUMN}].click()")
        times = browser.evaluate(_COLUMN.format(TIME_COLUMN))
        assert _numbers(times) == sorted(_numbers(times)) and times[-1] == ""
        browser.evaluate(f"document.querySelectorAll('th')[{TIME_COLUMN}].click()")
        down = browser.evaluate(_COLUMN.format(TIME_COLUMN))
        assert _numbers(down) == sorted(_numbers(times), reverse=True) and down[-1] == ""
        browser.evaluate("document.getElementById('failures').click()")
        assert browser.evaluate(_COLUMN.format(STATUS_COLUMN)) == ["failed", "failed"]
        browser.evaluate("document.getElementById('failures').click()")
        shot = browser.screenshot(tmp_path / "review.png")
    with open(shot, "rb") as handle:
        assert handle.read(8) == b"\x89PNG\r\n\x1a\n"
    keep = os.environ.get("USD_SKIN_TRANSFER_SCREENSHOTS")
    if keep:
        os.makedirs(keep, exist_ok=True)
        shutil.copy(shot, os.path.join(keep, "review.png"))

    # A rerun: up to date, no cluster; the earlier pictures still show. On a slow machine the
    # look-ahead would hand the failed stage to a cluster, which draws its shirt again: pin it.
    monkeypatch.setattr(runner, "CLUSTER_START_SECONDS", float("inf"))
    assert main(argv) == 1
    with Browser() as browser:
        browser.open(page.as_uri())
        assert browser.problems() == []
        assert browser.evaluate(_COLUMN.format(STATUS_COLUMN)) == ["up-to-date"] * 4 + ["failed"] * 2
        # Nothing was computed for the up-to-date garments: their counts are blank, not 0.
        for column in (MATCHED_COLUMN, MATCHED_COLUMN + 1):
            assert browser.evaluate(_COLUMN.format(column))[:4] == [""] * 4
        images = browser.evaluate(_IMAGES)
        assert len(images) == 4 and all(complete and width > 0 for _, complete, width in images)
