"""The demo report in a real browser (headless Chromium): it loads, every figure decodes, nothing
overflows the page, and the rendered page is not blank."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from tests.report.helpers import chromium, run_chromium

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(chromium() is None, reason="headless Chromium not installed (Debian: apt-get install chromium); "
                                                  "the report's rendering in a browser is not checked"),
]

WIDTH = 1280
PROBE = """<script>
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const out = document.createElement('pre');
  out.id = 'probe';
  out.textContent = JSON.stringify({
    images: imgs.length,
    loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
    widths: imgs.map(i => i.naturalWidth),
    shown: imgs.map(i => Math.round(i.getBoundingClientRect().width)),
    sections: [...document.querySelectorAll('h2')].map(h => h.textContent),
    tables: document.querySelectorAll('table').length,
    pageWidth: document.documentElement.scrollWidth,
  });
  document.body.appendChild(out);
});
</script>"""


def test_report_loads_with_its_figures_in_chromium(demo_run, tmp_path):
    page = tmp_path / "probe.html"
    html = (demo_run / "report.html").read_text(encoding="utf-8")
    page.write_text(html.replace("</body>", PROBE + "</body>"))
    proc = run_chromium([f"--window-size={WIDTH},2000", "--virtual-time-budget=20000", "--dump-dom",
                         page.as_uri()], tmp_path / "profile")
    m = re.search(r'<pre id="probe">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"the probe did not run (chromium exit {proc.returncode}): {proc.stderr[-2000:]}"
    info = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    figures = html.count("<img")  # every embedded figure (7 on the demo: EMG ... metabolic power ... identification)
    assert figures >= 7 and info["images"] == figures and info["loaded"] == figures
    assert min(info["widths"]) >= 600 and min(info["shown"]) >= 400
    assert info["sections"][:3] == ["Overview", "EMG agreement", "Gait events"]
    assert info["tables"] >= 10
    assert info["pageWidth"] <= WIDTH, "a table or figure is wider than the window (horizontal scrolling)"


def test_report_screenshot_is_not_blank(demo_run, tmp_path):
    from PIL import Image

    shot = tmp_path / "report.png"
    proc = run_chromium([f"--window-size={WIDTH},3000", "--hide-scrollbars", f"--screenshot={shot}",
                         (demo_run / "report.html").as_uri()], tmp_path / "profile")
    assert shot.is_file(), f"no screenshot (chromium exit {proc.returncode}): {proc.stderr[-2000:]}"
    img = np.asarray(Image.open(shot).convert("L"), float)
    assert img.shape == (3000, WIDTH)
    assert img.std() > 20  # text, tables and plots, not a blank page
    dark = (img < 100).mean()
    assert 0.005 < dark < 0.5
