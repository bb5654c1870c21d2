"""The report rendered in headless Chromium: images decode and are not blank, the tables
are there, no console error, nothing wider than a 1400 px window outside a scroll box.
Skipped, saying so, where no Chromium is installed (`.ci/run` installs it)."""

from __future__ import annotations

import base64
import io
from pathlib import Path

import pytest

from acc_sumo.batch.report_browser import check_page, find_chromium, screenshot
from acc_sumo.cli import main

pytestmark = pytest.mark.skipif(
    find_chromium() is None,
    reason="no Chromium on PATH (apt-get install chromium; .ci/run installs it): "
    "the report is not checked in a browser",
)

# a 1x1 white PNG (blank) and a page with every defect the check must find
_WHITE = base64.b64encode(bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010806000000"
    "1f15c4890000000d49444154789c63f8ffffff7f0009fb03fd2a86e38a0000000049454e44ae426082"
)).decode()  # fmt: skip
_BAD = (
    "<!DOCTYPE html><html><head><meta charset='utf-8'></head><body>"
    "<table class='wide' style='width:2200px'><tr><td>x</td></tr></table>"
    "<div style='overflow-x:auto'><table class='ok' style='width:2200px'><tr><td>y</td>"
    f"</tr></table></div><img alt='blank' src='data:image/png;base64,{_WHITE}'>"
    "<img alt='broken' src='data:image/png;base64,AAAA'>"
    "<script>console.error('boom')</script></body></html>"
)


def test_the_check_finds_each_defect(tmp_path: Path) -> None:
    page = tmp_path / "bad.html"
    page.write_text(_BAD)
    c = check_page(page)
    assert c.viewport == 1400 and c.tables == ["wide", "ok"]
    assert any(w.startswith("table.wide") for w in c.too_wide)
    assert not any("table.ok" in w for w in c.too_wide)  # inside a scroll container
    assert c.blank_images == ["blank"] and c.broken_images == ["broken"]
    assert any("boom" in e for e in c.errors)


def test_report_renders_in_chromium(tmp_path: Path) -> None:
    """A paper-study folder (numpy demo, all seven configurations, two starts): the
    report and its screenshot, written to the folder by `acc-sumo report`."""
    out = tmp_path / "paper"
    assert main(["demo", "--out", str(out), "--vf0", "18", "24", "--horizon", "2",
                 "--workers", "2"]) == 0  # fmt: skip
    assert main(["report", str(out)]) == 0
    c = check_page(out / "report.html", width=1400)
    assert c.errors == []
    assert len(c.images) >= 7 and c.broken_images == [] and c.blank_images == []
    assert {"compact", "reach", "claims", "summary"} <= set(c.tables)
    assert c.too_wide == [] and c.scroll_width <= c.viewport
    import matplotlib.image as mpimg

    shot = out / "report.png"
    assert shot.is_file()  # written by `acc-sumo report` (Chromium present)
    img = mpimg.imread(io.BytesIO(shot.read_bytes()), format="png")
    assert img.shape[1] == 1400 and img.shape[0] >= 900 and img.std() > 0.02
    again = screenshot(out / "report.html", tmp_path / "again.png", width=1400, height=600)
    assert mpimg.imread(str(again)).shape[:2] == (600, 1400)
