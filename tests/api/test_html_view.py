"""``armcosim plot RUN ... --html``: one self-contained HTML file, opened in a real headless browser
(Debian's chromium), offline; the screenshot shows the plot, the rendered page offers every signal (issue 28)."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from armcosim import cli

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"

pytestmark = [pytest.mark.integration, pytest.mark.extra("html", "plotly")]

#: Set by .ci/run, which installs chromium (apt-get) when the machine has none.
REQUIRE = os.environ.get("ARMCOSIM_REQUIRE_EXTRAS", "") not in ("", "0")


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        reason = ("needs Debian's package 'chromium' (a real headless browser): apt-get install -y chromium "
                  "(.ci/run installs it)")
        if REQUIRE:
            pytest.fail(reason + " [ARMCOSIM_REQUIRE_EXTRAS is set]", pytrace=False)
        pytest.skip(reason)
    return exe


def _browser(exe: str, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    """Headless chromium, no network at all (a proxy that does not exist), a private profile."""
    return subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                           "--no-first-run", "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
                           f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=8000", *args],
                          capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="module")
def view(fmu_dir, tmp_path_factory):
    base = tmp_path_factory.mktemp("html")
    for name, extra in (("a", []), ("b", ["--set", "plant.m_b=2.5"])):
        assert cli.main(["run", str(CASE1), "--stop", "0.5", "--out", str(base / name), "--quiet", *extra]) == 0
    assert cli.main(["plot", str(base / "a"), str(base / "b"), "--html", "--vars", "controller.p_hat[1:2]",
                     "--out", str(base / "view")]) == 0
    return base


def test_the_file_is_self_contained_and_offers_every_signal(view):
    from armcosim.results import load

    text = (view / "view" / "index.html").read_text()
    assert not re.search(r"<script[^>]+src=", text)                     # nothing loaded from elsewhere
    assert not re.search(r"""<link[^>]+href=["']https?:""", text)
    assert "Plotly.newPlot" in text and len(text) > 3_000_000           # plotly.js inlined (some MB)
    for run in ("a", "b"):
        r = load(view / run)
        for c in r.columns[1:]:
            if r.data.dtype[c].kind in "biuf":
                assert f"{run}: " in text and f"{c} [" in text, c


def test_headless_chromium_renders_it_offline(view, tmp_path):
    exe = _chromium()
    page = (view / "view" / "index.html").as_uri()
    # the DOM after plotly ran: a legend entry per signal and run, the chosen ones drawn, zoom in the mode bar
    done = _browser(exe, tmp_path, "--dump-dom", page)
    assert done.returncode == 0, done.stderr[-2000:]
    dom = done.stdout
    from armcosim.results import load
    n_signals = sum(1 for c in load(view / "a").columns[1:] if load(view / "a").data.dtype[c].kind in "biuf")
    legend = re.findall(r'class="legendtext"', dom)
    assert len(legend) == 2 * n_signals, (len(legend), n_signals)
    drawn = set(re.findall(r'<g class="trace scatter (trace\w+)"', dom))  # (the range slider draws them again)
    assert len(drawn) == 4, drawn                                        # p_hat[1], p_hat[2] of two runs
    assert 'data-title="Zoom"' in dom                                    # the zoom tool is there
    # a screenshot: not blank, and the two drawn signals' colours are on it
    shot = tmp_path / "view.png"
    done = _browser(exe, tmp_path, f"--screenshot={shot}", "--window-size=1400,900", "--hide-scrollbars", page)
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    from matplotlib.image import imread
    img = (imread(str(shot))[..., :3] * 255).round().astype(int)
    assert img.shape[:2] == (900, 1400)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50               # a plot, not a blank page
    from armcosim.interactive import html_figure
    fig = html_figure([view / "a", view / "b"], show=["controller.p_hat[1:2]"])
    colours = {t.line.color for t in fig.data if t.visible is True}
    assert len(colours) == 2
    for hexc in colours:
        rgb = np.array([int(hexc[i:i + 2], 16) for i in (1, 3, 5)])
        close = np.all(np.abs(img - rgb) <= 12, axis=-1)
        assert close.sum() > 200, (hexc, int(close.sum()))              # a drawn line of that colour
    keep = os.environ.get("ARMCOSIM_KEEP_SCREENSHOT")
    if keep:
        shutil.copy(shot, keep)
