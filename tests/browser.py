"""Headless Chromium for page tests: open a page at a given window size, run a probe script after it has loaded,
and read back what the probe found (the page is copied with the probe injected; --dump-dom prints the DOM once
the scripts have run)."""
from __future__ import annotations

import html
import json
import shutil
import subprocess
from pathlib import Path

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SKIP_REASON = "chromium is not installed (apt-get install chromium; .ci/run does)"

#: What a probe reports of any page: each image's natural and shown size, each table that is wider than the box
#: it sits in without that box scrolling it, the page's own width against the window's, console errors.
LAYOUT = """
function layout() {
  var root = document.documentElement, out = {errors: window.__errors, width: root.scrollWidth,
                                              window: root.clientWidth, images: [], overflowing: []};
  Array.prototype.forEach.call(document.images, function (i) {
    var r = i.getBoundingClientRect();
    out.images.push({alt: i.alt, natural: i.naturalWidth, naturalHeight: i.naturalHeight, shown: r.width,
                     top: r.top + window.scrollY});
  });
  Array.prototype.forEach.call(document.querySelectorAll('table'), function (t) {
    var box = t.parentElement, style = getComputedStyle(box);
    var scrolls = style.overflowX === 'auto' || style.overflowX === 'scroll';
    var tr = t.getBoundingClientRect(), br = box.getBoundingClientRect();
    if ((!scrolls && tr.right > br.right + 1) || br.right > root.clientWidth + 1)
      out.overflowing.push({id: t.id, width: tr.width, box: br.width, scrolls: scrolls});
  });
  return out;
}
"""


def probe(page: Path, body: str, tmp: Path, *, width: int = 1400, height: int = 1000) -> dict:
    """Open `page` at width x height and return the JSON the probe `body` (JavaScript that sets `result`, an
    object; `layout()` is there to call) makes once the page has loaded."""
    script = f"""<script>
    window.__errors = [];
    window.addEventListener('error', function (e) {{ window.__errors.push(String(e.message)); }});
    {LAYOUT}
    window.addEventListener('load', function () {{
      var result = {{}};
      {body}
      var pre = document.createElement('pre'); pre.id = 'probe'; pre.textContent = JSON.stringify(result);
      document.body.appendChild(pre);
    }});
    </script>"""
    text = page.read_text()
    probed = tmp / f"probed-{page.name}"
    probed.write_text(text.replace("<head>", "<head>" + script, 1))
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp / 'profile'}",
             "--proxy-server=127.0.0.1:9", "--hide-scrollbars", f"--window-size={width},{height}"]
    dom = subprocess.run([CHROMIUM, *flags, "--dump-dom", probed.as_uri()], capture_output=True, text=True,
                         timeout=180)
    start = dom.stdout.find('<pre id="probe">')
    assert start >= 0, dom.stderr[-2000:]
    found = dom.stdout[start + len('<pre id="probe">'):dom.stdout.find("</pre>", start)]
    return json.loads(html.unescape(found))
