"""A 1000-row synthetic sweep's report: small (index.html ≤ 2 MB, a scenario ≤ 100 KB with its signals) and
rendered by headless Chromium: a screenshot that is not a blank page, the filters working from the URL."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from report_bench import browser_command, chromium, screenshot, synthetic_results  # noqa: E402

sys.path.remove(str(REPO / "benchmarks"))

from exsce.bdd.run.report import write_reports  # noqa: E402

N = 1000


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sweep1000")
    write_reports(root, synthetic_results(root, N, with_signals=3))
    return root


def _browser() -> str:
    exe = chromium()
    if exe is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    return exe


def test_index_of_1000_rows_is_small_and_links_every_page(report: Path) -> None:
    page = (report / "index.html").read_text()
    assert len(page.encode()) <= 2_000_000
    assert len(page.encode()) <= 400 * N  # ~320 bytes a row: 10 000 rows stay a few MB
    links = re.findall(r'<a href="(scenarios/[0-9a-f]{16}\.html)">', page)
    assert len(links) == N and all((report / link).is_file() for link in links)
    assert "<svg" not in page and 'src="' not in page


def test_a_scenario_with_its_signals_takes_at_most_100_kb(report: Path) -> None:
    for i in range(3):  # 10 s at 1 kHz: ee_dist at full rate, 24 signals decimated
        key = f"{i:016x}"
        page = report / "scenarios" / f"{key}.html"
        npz = report / "work" / key / "signals.npz"
        assert "<svg" in page.read_text()
        assert 5_000 < page.stat().st_size + npz.stat().st_size <= 100_000


def test_chromium_renders_the_1000_row_index(report: Path, tmp_path: Path) -> None:
    exe = _browser()
    png = tmp_path / "index.png"
    screenshot(exe, (report / "index.html").as_uri(), png, tmp_path / "profile", size="1280,1600")
    img = Image.open(png).convert("RGB")
    assert img.size == (1280, 1600)
    colours = img.getcolors(maxcolors=1 << 16) or []
    assert len(colours) > 20  # text, borders, row colours: not a blank page
    white = sum(c for c, rgb in colours if rgb == (255, 255, 255))
    assert white < 0.9 * img.size[0] * img.size[1]
    have = {rgb for _, rgb in colours}
    for css in ("e3f4e3", "fbe3e3", "fff3cd", "eadcf5"):  # passed, failed, undefined, error rows are on screen
        assert tuple(int(css[k : k + 2], 16) for k in (0, 2, 4)) in have, css


def test_chromium_filters_rows_by_the_url_fragment(report: Path, tmp_path: Path) -> None:
    exe = _browser()
    url = (report / "index.html").as_uri() + "#status=passed&target=mujoco"
    dom = subprocess.run(
        browser_command(exe, tmp_path / "profile", "--dump-dom", url),
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    ).stdout
    rows = re.findall(r"<tr ([^>]*)>", dom.split('<tbody id="rows">', 1)[1])
    assert len(rows) == N
    shown = [r for r in rows if "hidden" not in r]
    # passed: i % 6 in (0, 1, 2); mujoco: i % 3 == 1 (i % 6 in (1, 4), 4 undefined): each filter removes rows the
    # other keeps, so both must work for exactly the rows i % 6 == 1 to stay
    expected = sum(1 for i in range(N) if i % 6 == 1)
    assert len(shown) == expected and all('class="passed"' in r and 'data-t="mujoco"' in r for r in shown)
    assert re.search(rf'<output id="shown">{expected} shown</output>', dom)
