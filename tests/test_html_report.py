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
                     ("estimator_comparison", "Estimators"), ("feasibility_map", "Feasibility"),
                     ("noise_budget_.+", "Noise budget"), ("sensitivity", "Sensitivity")]
TABLES = ("claims.md", "summary.csv", "feasibility.csv", "sensitivity.csv", "sensitivity.md", "monte_carlo.csv",
          "monte_carlo_pulls.csv", "monte_carlo.md")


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
    url = (work / "results" / "report.html").as_uri()
    dom = _chromium(work, "--dump-dom", url)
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

    shot = work / "results" / "report_screenshot.png"
    _chromium(work, f"--screenshot={shot}", "--window-size=1400,1800", url)
    assert shot.stat().st_size > 10_000 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (ROOT / "results").mkdir(exist_ok=True)
    shutil.copy(shot, ROOT / "results" / "report_screenshot.png")
