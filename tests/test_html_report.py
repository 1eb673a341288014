"""The Snakemake HTML report of a small run, rendered in a headless browser (Debian's chromium)."""

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

#: figure name (full match) -> report category; every figure this run draws must match one
FIGURE_CATEGORIES = [("orbits", "Orbits"), ("jitter_.+", "Jitter"), ("monte_carlo_residual_.+", "Monte Carlo"),
                     ("residual_.+", "Residuals"), ("coefficients_.+|condition_numbers", "Coefficients"),
                     ("estimator_comparison", "Estimators"), ("feasibility_map|allocation_map", "Feasibility"),
                     ("noise_budget_.+", "Noise budget"), ("sensitivity", "Sensitivity")]
TABLES = ("claims.md", "summary.csv", "feasibility.csv", "allocation.csv", "sensitivity.csv", "sensitivity.md", "monte_carlo.csv",
          "monte_carlo_pulls.csv", "monte_carlo.md")
#: the browser window the first page is checked in
WINDOW = (1400, 2000)
#: run in the test's own copy of a page: after the page has drawn (React, then the rule graph),
#: measure the title, the claims table and the front page (docutils' ``.document``) in the first
#: view and write the numbers into the DOM, hidden, where ``--dump-dom`` shows them
LAYOUT_PROBE = """<script>
window.addEventListener("load", () => setTimeout(() => {
  const box = (el) => el && (({top, bottom, left, right}) => ({top, bottom, left, right}))(el.getBoundingClientRect());
  const title = document.querySelector("h1.title"), table = document.querySelector("table.claims");
  const page = title && title.closest(".document");
  // wider than the window, or its content wider than itself (cut off, or spilling over its edge)
  const wide = (page ? [page, ...page.querySelectorAll("*")] : [])
    .filter((el) => el.getBoundingClientRect().right > innerWidth + 0.5 || el.scrollWidth > el.clientWidth + 1)
    .map((el) => `<${el.tagName.toLowerCase()} class="${el.className}">: ${el.scrollWidth} px in ${el.clientWidth} px`);
  const probe = document.createElement("pre");
  probe.id = "layout-probe";
  probe.hidden = true;  // out of the screenshot
  probe.textContent = JSON.stringify({window: [innerWidth, innerHeight], scrollY, title: box(title),
    table: box(table), wide, page: [document.documentElement.scrollWidth, document.documentElement.clientWidth]});
  document.body.append(probe);
}, 1000));
</script>"""


def _chromium(work: Path, *args: str) -> str:
    # a private profile: no state shared with another chromium of the machine
    res = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                          f"--user-data-dir={work / '.chromium'}", "--virtual-time-budget=20000", *args],
                         cwd=work, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout


def _text(dom: str) -> str:
    """Visible text of a DOM dump: tags, scripts and styles removed, whitespace collapsed."""
    dom = re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.S | re.I)
    return html.unescape(re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", dom)))


def _embedded(page: str, name: str) -> dict:
    """A JSON object the report embeds as ``var NAME = {...};`` (its results and categories)."""
    match = re.search(rf"var {name} = (\{{.*?\}});\n", page, re.S)
    assert match, f"no {name} in the report"
    return json.loads(match.group(1))


def _expected_category(name: str) -> str:
    return next(cat for pattern, cat in FIGURE_CATEGORIES if re.fullmatch(pattern, name))


def _render(work: Path, page: Path, screenshot: Path | None = None) -> tuple[str, dict]:
    """``page`` in a WINDOW-sized chromium: its DOM after its scripts ran and what LAYOUT_PROBE
    measured, from a copy with the probe beside it; one browser run (and its screenshot, if asked)."""
    probed = page.with_name(page.stem + "_probed.html")
    text = page.read_text(encoding="utf-8")
    cut = text.rindex("</body>")
    probed.write_text(text[:cut] + LAYOUT_PROBE + text[cut:], encoding="utf-8")
    shot = [f"--screenshot={screenshot}"] if screenshot else []
    dom = _chromium(work, "--dump-dom", *shot, f"--window-size={WINDOW[0]},{WINDOW[1]}", probed.as_uri())
    found = re.search(r'<pre id="layout-probe" hidden="">(.*?)</pre>', dom, re.S)
    assert found, "the layout probe did not run"
    return dom, json.loads(html.unescape(found.group(1)))


def _layout_problems(layout: dict) -> list[str]:
    """Why the title or the claims table is not readable in the first view (empty: it is)."""
    width, height = layout["window"]
    problems = []
    for name in ("title", "claims table"):
        box = layout[name.split()[-1]]
        if box is None:
            problems.append(f"no {name}")
        elif not 0 <= box["top"] < height:
            problems.append(f"the {name} is not in the first view: its top at {box['top']:.0f} px "
                            f"of a {height} px window (scrollY {layout['scrollY']})")
        elif box["left"] < 0 or box["right"] > width:
            problems.append(f"the {name} leaves the {width} px window: {box['left']:.0f}-{box['right']:.0f} px")
    problems += [f"too wide: {element}" for element in layout["wide"]]
    if layout["page"][0] > layout["page"][1]:
        problems.append(f"the page scrolls sideways: {layout['page'][0]} px in {layout['page'][1]} px")
    return problems


def _ink(png: Path, box: dict) -> float:
    """Share of dark (text) pixels in the visible part of a box of a screenshot (pillow comes with matplotlib)."""
    from PIL import Image

    with Image.open(png) as image:
        assert image.size == WINDOW
        left, top = max(round(box["left"]), 0), max(round(box["top"]), 0)
        right, bottom = min(round(box["right"]), WINDOW[0]), min(round(box["bottom"]), WINDOW[1])
        if right <= left or bottom <= top:
            return 0.0
        gray = image.convert("L").crop((left, top, right, bottom))
    return sum(gray.histogram()[:128]) / (gray.width * gray.height)


@pytest.mark.slow
@pytest.mark.xdist_group("monte_carlo_dag")
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium); "
                                             ".ci/run installs it")
def test_the_html_report_renders_the_claims_and_every_figure_category(monte_carlo_dag, snakemake, tmp_path):
    """The report of the small Monte Carlo DAG (conftest.MONTE_CARLO_DAG: every stage that draws a
    figure, once), built in a copy of its run."""
    work = tmp_path / "report"
    shutil.copytree(monte_carlo_dag.work, work, symlinks=True)
    res = snakemake(work, *monte_carlo_dag.args, "--report", "results/report.html")
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    page = (work / "results" / "report.html").read_text(encoding="utf-8")

    # every figure and table of the run is in the report, in its stage's category, with a caption
    results, categories = _embedded(page, "results"), _embedded(page, "categories")
    placed = {path: cat for cat, subcats in categories.items() for paths in subcats.values() for path in paths}
    expected = {f"results/figures/{p.name}": _expected_category(p.stem)
                for p in (work / "results" / "figures").glob("*.png")}
    expected.update({f"results/{name}": "Tables" for name in TABLES})
    assert len(expected) > 15 and set(expected.values()) == {c for _, c in FIGURE_CATEGORIES} | {"Tables"}
    assert placed == expected
    assert all(results[path]["caption"].strip() for path in expected)
    assert "fig:Jitter_single" in results["results/figures/jitter_asd_single_off.png"]["caption"]
    # a caption's Jinja wildcards are rendered: the noise budget names its variant
    assert "single_off" in results["results/figures/noise_budget_single_off.png"]["caption"]
    assert results["results/figures/residual_single_off_C3_14_hf.png"]["labels"]["channel"] == "C3_14"

    # the page is a React app: what a reader sees is the DOM after its scripts ran
    shot = work / "results" / "report_screenshot.png"
    dom, layout = _render(work, work / "results" / "report.html", shot)
    assert shot.stat().st_size > 10_000 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (ROOT / "results").mkdir(exist_ok=True)
    shutil.copy(shot, ROOT / "results" / "report_screenshot.png")  # to look at, also when a check below fails
    menu = dom.split(">Results</li>", 1)[1].split("</ul>", 1)[0]  # the navigation's list of categories
    assert sorted(re.findall(r"<span>([^<]+)</span>", menu)) == sorted(set(expected.values()))
    table = re.search(r'<table[^>]*class="claims[^"]*".*?</table>', dom, re.S)
    assert table, "no claims table in the rendered page"
    assert "Claims of the paper, checked with this run" in _text(table.group(0))
    rendered = [[_text(cell).strip() for cell in re.findall(r"<td>(.*?)</td>", tr, re.S)]
                for tr in re.findall(r"<tr>(.*?)</tr>", table.group(0), re.S)]
    claims = (work / "results" / "claims.md").read_text(encoding="utf-8")
    rows = [[cell.strip().replace("**", "") for cell in line.strip().strip("|").split(" | ")]
            for line in claims.split("\n## ")[0].splitlines() if re.match(r"\| [1-7] \|", line)]
    assert len(rows) == 7 and [r for r in rendered if r] == rows  # each claim, verdict and evidence
    assert "Claims of the paper, checked with this run" in _text(dom.replace(table.group(0), ""))  # claims.md in full

    # the first view at 1400 px: the title and the claims table in it, nothing wider than the window
    assert layout["window"][0] == WINDOW[0] and _layout_problems(layout) == [], layout
    # and drawn there: text where the probe found the title and the table
    assert _ink(shot, layout["title"]) > 0.01 and _ink(shot, layout["table"]) > 0.01


#: what the report did at 1400 px: a page taller than the window centred in a scrolling box
#: (its title above the box), a table wider than its column and a long line cut off in a <pre>
CUT_OFF_PAGE = """<html><body style="margin: 0">
<div style="display: flex; align-items: center; height: 100vh; overflow: auto">
<div class="document" style="width: 300px">
<h1 class="title">A title</h1>
<table class="claims" style="width: 1600px"><tr><td>1</td><td>a claim</td><td>PASS</td></tr></table>
<pre style="overflow-x: auto">| 1 | a claim on a line longer than its column | PASS | evidence |</pre>
<div style="height: 4000px"></div>
</div></div></body></html>"""
#: the same parts laid out as the report now does: from the top, the table and the <pre> in the column
READABLE_PAGE = (CUT_OFF_PAGE.replace("align-items: center", "align-items: flex-start")
                 .replace('style="width: 1600px"', 'style="width: 100%"')
                 .replace('style="overflow-x: auto"', 'style="white-space: pre-wrap"'))


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)")
def test_the_layout_check_fails_on_a_cut_off_title_and_a_table_wider_than_the_window(tmp_path):
    """The first-view check of the report, on two small pages: it reports each defect and passes the fixed page."""
    for name, text in (("cut_off", CUT_OFF_PAGE), ("readable", READABLE_PAGE)):
        (tmp_path / f"{name}.html").write_text(text, encoding="utf-8")
    problems = _layout_problems(_render(tmp_path, tmp_path / "cut_off.html")[1])
    assert any(p.startswith("the title is not in the first view: its top at -") for p in problems), problems
    assert any(p.startswith("the claims table is not in the first view") for p in problems), problems
    assert any(p.startswith('too wide: <table class="claims">: 1600 px') for p in problems), problems
    assert any(p.startswith("too wide: <pre") for p in problems), problems
    assert any(p.startswith('too wide: <div class="document">') for p in problems), problems
    assert _layout_problems(_render(tmp_path, tmp_path / "readable.html")[1]) == []
