"""Figures of 3D results a person reads: the static PNG and the HTML page one can turn.

The page is opened in a real headless Chromium (skipped, with the reason,
when none is installed): it must load with no error in the console and
its screenshot must not be blank.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

import icr_opt
from icr_opt.cli import main

pytest.importorskip("trimesh")

CORNERS = [[0.5, 0.3, 0.2], [-0.5, -0.3, 0.2], [0.5, -0.3, -0.2], [-0.5, 0.3, -0.2]]


@pytest.fixture(scope="module")
def coarse_box_result():
    """A box of 8 vertices: every region is one corner (the case of '(1 vertices)' and invisible regions)."""
    from icr_opt.io import object_from_dict

    obj = object_from_dict({"dim": 3, "friction": 1.0, "links": [{"box": {"extents": [1.0, 0.6, 0.4]}}]}, "<t>")
    grasp = icr_opt.Grasp([{"link": 0, "point": p} for p in CORNERS]).resolve(obj)
    assert icr_opt.analyze_grasp(obj, grasp).force_closure
    return obj, icr_opt.compute_icrs(obj, grasp)


def test_static_figure_says_one_vertex_shows_it_and_puts_q_in_the_title(coarse_box_result):
    import matplotlib

    matplotlib.use("Agg")
    from icr_opt.plotting_mesh import figure_3d

    obj, res = coarse_box_result
    assert all(r.size == 1 for r in res.regions)
    fig = figure_3d(obj, result=res, title="box", view=(40.0, 10.0))
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels and all("1 vertex," in lb and "vertices" not in lb for lb in labels)
    assert f"Q = {res.quality:.4g}" in ax.get_title()
    # one dot per region point besides the contact markers
    dots = [c for c in ax.collections if c.__class__.__name__ == "Path3DCollection"]
    assert len(dots) >= 2 * len(res.regions)
    assert (ax.elev, ax.azim) == (40.0, 10.0)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_interactive_figure_has_links_regions_contacts_and_a_legend_with_areas(coarse_box_result):
    pytest.importorskip("plotly")
    from icr_opt.plotting import figure_interactive

    obj, res = coarse_box_result
    fig = figure_interactive(obj, result=res, title="box")
    names = [t.name for t in fig.data if t.showlegend]
    assert "link 0" in names
    areas = res.areas(obj)
    for c in range(len(res.regions)):
        assert any(n and n.startswith(f"contact {c}:") and "1 vertex, area" in n and f"{areas[c]:.3g}" in n
                   for n in names)
    assert "Q = " in fig.layout.title.text


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no headless Chromium on this machine (Debian: apt-get install chromium)")


_PROBE = """<script>
window.__errors = [];
window.addEventListener("error", e => window.__errors.push("error: " + e.message));
const __err = console.error.bind(console);
console.error = (...a) => { window.__errors.push("console.error: " + a.join(" ")); __err(...a); };
</script>"""

_REPORT = """<script>
setTimeout(() => {
  const div = document.querySelector(".js-plotly-plot");
  const ok = div && div._fullLayout && document.querySelectorAll("canvas").length > 0;
  const out = document.createElement("pre");
  out.id = "probe";
  out.textContent = JSON.stringify({rendered: !!ok, errors: window.__errors});
  document.body.appendChild(out);
}, 1500);
</script>"""


def test_html_page_renders_in_headless_chromium_without_console_errors(tmp_path, coarse_box_result):
    pytest.importorskip("plotly")
    chromium = _chromium()
    page = tmp_path / "view.html"
    assert main(["solve", "hinged_3d", "--plot", str(page), "--quiet"]) == 0
    html = page.read_text(encoding="utf-8")
    assert "<script src=" not in html.lower()            # plotly's script is embedded: opens offline
    probed = tmp_path / "probed.html"
    probed.write_text(html.replace("<head>", "<head>" + _PROBE, 1).replace("</body>", _REPORT + "</body>", 1),
                      encoding="utf-8")
    shot = tmp_path / "shot.png"
    flags = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
             "--no-first-run", "--disable-extensions", "--window-size=900,700", "--virtual-time-budget=4000",
             f"--user-data-dir={tmp_path / 'profile'}"]
    run = subprocess.run([chromium, *flags, f"--screenshot={shot}", "--dump-dom", probed.as_uri()],
                         capture_output=True, text=True, timeout=240)
    start = run.stdout.find('<pre id="probe">')
    assert start >= 0, run.stderr[-2000:]
    report = json.loads(run.stdout[start + len('<pre id="probe">'):run.stdout.find("</pre>", start)]
                        .replace("&quot;", '"').replace("&amp;", "&"))
    assert report == {"rendered": True, "errors": []}
    import matplotlib.image

    img = matplotlib.image.imread(shot)[..., :3]
    drawn = np.any(np.abs(img - img[0, 0]) > 0.1, axis=2)   # pixels unlike the background
    assert drawn.mean() > 0.02 and img.std() > 0.02
