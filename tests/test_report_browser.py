"""report.html in headless Chromium: every figure loads, nothing points outside the file."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mocapik.pipeline.runner import run_pipeline
from mocapik.synth import SynthOptions, generate, write_dataset

CHECK = """<script>
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const ok = imgs.filter(i => i.complete && i.naturalWidth > 0).length;
  document.body.setAttribute('data-images', ok + '/' + imgs.length);
});
</script>"""


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("headless Chromium is missing: .ci/run installs Debian's chromium package")


def _browser(*args: str, user_dir: Path) -> subprocess.CompletedProcess[str]:
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run",
             f"--user-data-dir={user_dir}", "--virtual-time-budget=5000"]  # fmt: skip
    return subprocess.run([_chromium(), *flags, *args], capture_output=True, text=True,
                          timeout=180, check=False)  # fmt: skip


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("browser")
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, seed=8)), root / "ds")
    result = run_pipeline(root / "ds", root / "out")
    assert result.report is not None
    return result.report


def test_report_has_no_outside_references(report: Path) -> None:
    text = report.read_text()
    assert not re.search(r"<script[^>]*\bsrc\s*=", text)  # every script is inline
    page = re.sub(r"<script>.*?</script>", "", text, flags=re.S)  # the page, not plotly.js
    refs = re.findall(r"""(?:src|href|url)\s*[=(]\s*["']?([^"') >]+)""", page)
    assert refs, "expected embedded figures"
    outside = [r for r in refs if not (r.startswith("data:") or r.startswith("#"))]
    assert outside == []


PICK = """<script>
window.addEventListener('load', () => setTimeout(() => {
  const side = () => JSON.stringify(document.getElementById('fig3-side').data
    .filter(t => t.name === 'measured')[0].x);
  const picker = document.getElementById('trial-picker');
  document.body.setAttribute('data-first', picker.value + '|' + side());
  picker.value = String(picker.options.length - 1);
  picker.dispatchEvent(new Event('change'));
  const torso = document.getElementById('fig4').data.length;
  document.body.setAttribute('data-after', picker.value + '|' + side() + '|' + torso);
}, 500));
</script>"""


def test_picking_a_trial_changes_what_is_drawn(report: Path, tmp_path: Path) -> None:
    import json

    text = report.read_text()
    trials = json.loads(re.search(r"const MOCAPIK_TRIALS = (\[.*?\]);const MOCAPIK_COLOURS",
                                  text, flags=re.S).group(1))  # type: ignore[union-attr]
    probe = tmp_path / "pick.html"
    probe.write_text(text.replace("</body>", PICK + "</body>"))
    dom = _browser("--dump-dom", probe.as_uri(), user_dir=tmp_path / "profile3")
    assert dom.returncode == 0, dom.stderr[-2000:]
    first = re.search(r'data-first="(\d+)\|([^"]*)"', dom.stdout)
    after = re.search(r'data-after="(\d+)\|([^"|]*)\|(\d+)"', dom.stdout)
    assert first and after, dom.stdout[-1500:]
    k0, k1 = int(first.group(1)), int(after.group(1))
    assert k1 == len(trials) - 1 != k0
    unquote = lambda s: json.loads(s.replace("&quot;", '"'))  # noqa: E731
    # What is drawn is each picked trial's measured end posture, from the side (x).
    assert unquote(first.group(2)) == trials[k0]["series"]["measured"]["end"][0]
    assert unquote(after.group(2)) == trials[k1]["series"]["measured"]["end"][0]
    assert unquote(first.group(2)) != unquote(after.group(2))
    assert int(after.group(3)) == 3 * len(trials[k1]["series"])  # Figure 4: 3 angles a series


def test_every_figure_loads_in_chromium(report: Path, tmp_path: Path) -> None:
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text().replace("</body>", CHECK + "</body>"))
    dom = _browser("--dump-dom", probe.as_uri(), user_dir=tmp_path / "profile1")
    assert dom.returncode == 0, dom.stderr[-2000:]
    found = re.search(r'data-images="(\d+)/(\d+)"', dom.stdout)
    assert found, dom.stdout[:500]
    ok, total = int(found.group(1)), int(found.group(2))
    assert total >= 6 and ok == total


def test_screenshot_shows_the_report(report: Path, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    done = _browser(f"--screenshot={shot}", "--window-size=1280,2400", report.as_uri(),
                    user_dir=tmp_path / "profile2")  # fmt: skip
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    import matplotlib.image as mpimg

    pixels = np.asarray(mpimg.imread(shot))
    assert pixels.shape[0] >= 2000 and pixels.shape[1] >= 1200
    assert pixels[..., :3].std() > 0.05  # not a blank page


OVERLAP = """<script>
window.addEventListener('load', () => setTimeout(() => {
  const boxes = Array.from(document.querySelectorAll(
      'h1, h2, h3, p, table, img, select, .plot, details, ul'))
    .filter(e => !e.closest('.plot') || e.classList.contains('plot'))
    .filter(e => { const d = e.parentElement && e.parentElement.closest('details');
                   return !d || d.open; })  // what a closed details holds is not shown
    .map(e => [e, e.getBoundingClientRect()]).filter(([, r]) => r.width > 0 && r.height > 0);
  const bad = [];
  for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++) {
    const [a, ra] = boxes[i], [b, rb] = boxes[j];
    if (a.contains(b) || b.contains(a)) continue;
    const w = Math.min(ra.right, rb.right) - Math.max(ra.left, rb.left);
    const h = Math.min(ra.bottom, rb.bottom) - Math.max(ra.top, rb.top);
    if (w > 1 && h > 1) bad.push(a.tagName + '/' + b.tagName);
  }
  const wide = Array.from(document.querySelectorAll('img, table, .plot, .scroll'))
    .filter(e => !(e.parentElement && e.parentElement.closest('.scroll')))  // scrolls in its box
    .filter(e => e.getBoundingClientRect().right > document.documentElement.clientWidth + 1);
  document.body.setAttribute('data-overlaps', bad.length + ':' + bad.slice(0, 5).join(','));
  document.body.setAttribute('data-too-wide', String(wide.length));
}, 800));
</script>"""


@pytest.mark.parametrize("width", [900, 1280])
def test_nothing_overlaps_at_any_width_from_900_px(report: Path, tmp_path: Path,
                                                   width: int) -> None:  # fmt: skip
    probe = tmp_path / "overlap.html"
    probe.write_text(report.read_text().replace("</body>", OVERLAP + "</body>"))
    dom = _browser("--dump-dom", f"--window-size={width},2000", probe.as_uri(),
                   user_dir=tmp_path / f"profile-{width}")  # fmt: skip
    assert dom.returncode == 0, dom.stderr[-2000:]
    found = re.search(r'data-overlaps="(\d+):([^"]*)"', dom.stdout)
    wide = re.search(r'data-too-wide="(\d+)"', dom.stdout)
    assert found and wide, dom.stdout[-1500:]
    assert int(found.group(1)) == 0, found.group(2)  # headings, text, figures, tables apart
    assert int(wide.group(1)) == 0  # and none wider than the window
