"""A report checked in a real browser: headless Chromium, no driver library.

:func:`check_page` opens a copy of an HTML file in headless Chromium
(``--headless --dump-dom``) with a small script injected first in its ``<head>``. The
script records every page error, failed resource and ``console.error`` call from the
start, and once the page has loaded it measures, in the browser's own layout at the
given window width:

- every ``<img>``: decoded (``naturalWidth > 0``) and not blank (the standard deviation
  of its grey levels, drawn on a canvas, above :data:`BLANK_STD` on a 0..255 scale);
- the tables (their classes);
- every element that reaches beyond the viewport (``getBoundingClientRect`` past the
  window's width) without an ancestor that scrolls or clips horizontally
  (``overflow-x`` auto / scroll / hidden) and itself fits in the viewport;
- the page's scroll width and height.

It writes them as JSON into a ``<pre id="__report_check">`` that ``--dump-dom``
returns. :func:`screenshot` takes a PNG of the window (``--screenshot``). Chromium is
found on ``PATH`` (:func:`find_chromium`: ``chromium``, ``chromium-browser``,
``google-chrome``); it runs with its own throw-away profile folder and ``--no-sandbox``
(needed as root in containers).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acc_sumo.errors import AccSumoError

__all__ = ["BLANK_STD", "PageCheck", "check_page", "find_chromium", "screenshot"]

#: an image whose grey levels vary less than this (std on 0..255) counts as blank
BLANK_STD = 2.0
_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

_PROBE = """<script>
(function () {
  var errs = [];
  window.addEventListener('error', function (e) {
    var t = e.target;
    errs.push(t && t !== window && (t.src || t.href) ? 'failed to load ' + (t.src || t.href)
              .slice(0, 80) : 'error: ' + e.message);
  }, true);
  window.addEventListener('unhandledrejection', function (e) {
    errs.push('unhandled rejection: ' + e.reason);
  });
  var ce = console.error;
  console.error = function () {
    errs.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
    ce.apply(console, arguments);
  };
  function blankness(img) {
    var w = Math.min(img.naturalWidth, 300), h = Math.max(1, Math.round(
      img.naturalHeight * w / Math.max(1, img.naturalWidth)));
    var c = document.createElement('canvas'); c.width = w; c.height = h;
    var g = c.getContext('2d'); g.fillStyle = '#fff'; g.fillRect(0, 0, w, h);
    g.drawImage(img, 0, 0, w, h);
    var d = g.getImageData(0, 0, w, h).data, n = 0, s = 0, s2 = 0;
    for (var i = 0; i < d.length; i += 4) {
      var y = 0.299 * d[i] + 0.587 * d[i + 1] + 0.114 * d[i + 2]; n++; s += y; s2 += y * y;
    }
    return Math.sqrt(Math.max(0, s2 / n - (s / n) * (s / n)));
  }
  function clipped(el, vw) {
    for (var a = el; a && a !== document.documentElement; a = a.parentElement) {
      var ox = getComputedStyle(a).overflowX;
      if (a !== el && (ox === 'auto' || ox === 'scroll' || ox === 'hidden')) {
        var r = a.getBoundingClientRect();
        return r.left >= -1 && r.right <= vw + 1;
      }
    }
    return false;
  }
  window.addEventListener('load', function () {
    var vw = document.documentElement.clientWidth, wide = [];
    document.querySelectorAll('body *').forEach(function (el) {
      var r = el.getBoundingClientRect();
      if ((r.right > vw + 1 || r.left < -1) && r.width > 0 && !clipped(el, vw))
        wide.push(el.tagName.toLowerCase() + '.' + el.className + ' ' + Math.round(r.width) +
                  ' px');
    });
    var imgs = Array.prototype.map.call(document.images, function (im) {
      return {alt: im.alt, width: im.naturalWidth, height: im.naturalHeight,
              decoded: im.complete && im.naturalWidth > 0,
              std: im.naturalWidth > 0 ? blankness(im) : 0};
    });
    var tables = Array.prototype.map.call(document.querySelectorAll('table'),
      function (t) { return t.className; });
    var pre = document.createElement('pre'); pre.id = '__report_check';
    pre.textContent = JSON.stringify({images: imgs, tables: tables, errors: errs,
      too_wide: wide.slice(0, 50), viewport: vw,
      scroll_width: document.documentElement.scrollWidth,
      height: document.documentElement.scrollHeight});
    document.body.appendChild(pre);
  });
})();
</script>"""


@dataclass(frozen=True)
class PageCheck:
    """What the browser measured (see the module docstring); ``blank_images`` and
    ``broken_images`` list the ``alt`` texts of the failing images."""

    images: list[dict[str, Any]]
    tables: list[str]
    errors: list[str]
    too_wide: list[str]
    viewport: int
    scroll_width: int
    height: int

    @property
    def broken_images(self) -> list[str]:
        return [i["alt"] for i in self.images if not i["decoded"]]

    @property
    def blank_images(self) -> list[str]:
        return [i["alt"] for i in self.images if i["decoded"] and i["std"] <= BLANK_STD]


def find_chromium() -> str | None:
    """Path of a Chromium (or Chrome) executable on PATH, None if there is none."""
    for name in _NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(args: list[str], chromium: str | None, timeout: float) -> str:
    exe = chromium or find_chromium()
    if exe is None:
        raise AccSumoError(f"no Chromium found on PATH (looked for {', '.join(_NAMES)})")
    with tempfile.TemporaryDirectory(prefix="acc_sumo_chromium_") as prof:
        cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio",
               f"--user-data-dir={prof}", *args]  # fmt: skip
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as err:
            raise AccSumoError(f"Chromium did not finish within {timeout:g} s: {cmd}") from err
    if res.returncode != 0:
        raise AccSumoError(f"Chromium failed (exit {res.returncode}): {res.stderr[-2000:]}")
    return res.stdout


def check_page(html_path: Path | str, *, width: int = 1400, height: int = 900,
               chromium: str | None = None, timeout: float = 120.0) -> PageCheck:  # fmt: skip
    """Open ``html_path`` at a ``width`` x ``height`` px window; what the page measured."""
    src = Path(html_path)
    text = src.read_text(encoding="utf-8")
    probed = re.sub(r"<head>", "<head>" + _PROBE, text, count=1, flags=re.I)
    if probed == text:
        raise AccSumoError(f"{src} has no <head>: not a report page")
    with tempfile.TemporaryDirectory(prefix="acc_sumo_check_") as tmp:
        page = Path(tmp) / src.name
        page.write_text(probed, encoding="utf-8")
        dom = _run([f"--window-size={width},{height}", "--virtual-time-budget=30000",
                    "--dump-dom", page.as_uri()], chromium, timeout)  # fmt: skip
    m = re.search(r'<pre id="__report_check">(.*?)</pre>', dom, re.S)
    if m is None:
        raise AccSumoError(f"the page {src} did not finish loading in Chromium")
    import html as _html

    d = json.loads(_html.unescape(m.group(1)))
    return PageCheck(d["images"], d["tables"], d["errors"], d["too_wide"], int(d["viewport"]),
                     int(d["scroll_width"]), int(d["height"]))  # fmt: skip


def screenshot(html_path: Path | str, png_path: Path | str, *, width: int = 1400,
               height: int = 1000, chromium: str | None = None,
               timeout: float = 120.0) -> Path:  # fmt: skip
    """A PNG of the page's first ``width`` x ``height`` px in headless Chromium."""
    out = Path(png_path).resolve()
    _run([f"--window-size={width},{height}", "--virtual-time-budget=30000",
          f"--screenshot={out}", Path(html_path).resolve().as_uri()], chromium, timeout)
    if not out.is_file():
        raise AccSumoError(f"Chromium wrote no screenshot {out}")
    return out
