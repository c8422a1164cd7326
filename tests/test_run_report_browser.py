"""Synthetic sweeps' reports: small (index.html ≤ 2 MB for 1000 rows and for 10 000, a scenario ≤ 100 KB with its
signals) and rendered by headless Chromium: a screenshot that is not a blank page, the rows drawn from the page's
JSON a screenful at a time, every one reachable ("show all"), the filters and the sort working from the URL, quick
for 10 000 rows, hostile names shown as text."""

from __future__ import annotations

import json
import re
import sys
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from report_bench import SHOW_ALL, chromium, dump_dom, probe_dom, screenshot, synthetic_results  # noqa: E402

sys.path.remove(str(REPO / "benchmarks"))

from exsce.bdd.run.html import render_html  # noqa: E402
from exsce.bdd.run.report import write_reports  # noqa: E402
from exsce.bdd.run.results import sort_key  # noqa: E402
from test_report_escaping import HOSTILE, PATH, PATH_SHOWN, SHOWN  # noqa: E402
from test_report_escaping import _results as hostile_results  # noqa: E402

N = 1000
BIG = 10_000
PAGE = 200  # rows drawn at a time


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sweep1000")
    write_reports(root, synthetic_results(root, N, with_signals=3))
    return root


@pytest.fixture(scope="module")
def big(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sweep10000")  # index.html only (the pages: the 1000-row sweep)
    results = sorted(synthetic_results(root, BIG), key=sort_key)
    (root / "index.html").write_text(render_html(results, root), encoding="utf-8")
    return root


def _browser() -> str:
    exe = chromium()
    if exe is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    return exe


def _data(report: Path) -> dict[str, Any]:
    """index.html's rows: its one JSON block."""
    page = (report / "index.html").read_text(encoding="utf-8")
    (data,) = re.findall(r'<script type="application/json" id="data">(.*?)</script>', page, re.S)
    return json.loads(data)


def _number(row: list[Any]) -> int:
    """The synthetic scenario's number (``k:reach the cup -- <i>``)."""
    return int(row[3].rsplit(" ", 1)[1])


def _drawn(dom: str) -> list[tuple[str, int]]:
    """The rows the page drew: their class (status) and index in the data."""
    return [(c, int(i)) for c, i in re.findall(r'<tr class="([^"]*)" data-i="(\d+)">', dom)]


def _shown(dom: str) -> str:
    found = re.search(r'<output id="shown">(.*?)</output>', dom)
    assert found is not None
    return found.group(1)


def test_index_of_1000_rows_is_small_and_links_every_page(report: Path) -> None:
    page = (report / "index.html").read_text()
    assert len(page.encode()) <= 2_000_000
    assert len(page.encode()) <= 200 * N  # ~135 bytes a row: 10 000 rows stay well under 2 MB
    assert "<svg" not in page and 'src="' not in page
    data = _data(report)
    pages = [f"scenarios/{r[4]}.html" for r in data["rows"]]
    assert len(set(pages)) == N and all(re.fullmatch(r"scenarios/[0-9a-f]{16}\.html", p) for p in pages)
    assert all((report / p).is_file() for p in pages)
    assert sorted(map(_number, data["rows"])) == list(range(N))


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
    rows = _data(report)["rows"]
    dom, _ = dump_dom(exe, (report / "index.html").as_uri() + "#status=passed&target=mujoco", tmp_path / "profile")
    drawn = _drawn(dom.split('<tbody id="rows">', 1)[1])
    # passed: i % 6 in (0, 1, 2); mujoco: i % 3 == 1 (i % 6 in (1, 4), 4 undefined): each filter removes rows the
    # other keeps, so both must work for exactly the rows i % 6 == 1 to stay
    expected = sum(1 for i in range(N) if i % 6 == 1)
    assert expected < PAGE  # all on the first screen
    assert sorted(_number(rows[i]) for _, i in drawn) == [i for i in range(N) if i % 6 == 1]
    assert {c for c, _ in drawn} == {"passed"}
    assert [i for _, i in drawn] == sorted(i for _, i in drawn)  # the report's order
    assert _shown(dom) == f"{expected} of {N} shown ({expected} passed, 0 failed, 0 undefined, 0 error)"
    assert '<button type="button" id="more" hidden="">' in dom  # nothing more to show


def test_10000_rows_are_small_load_quickly_and_filter_by_the_fragment(big: Path, tmp_path: Path) -> None:
    size = (big / "index.html").stat().st_size
    assert size <= 2_000_000, size  # ~1.3 MB
    rows = _data(big)["rows"]
    assert len(rows) == BIG and sorted(map(_number, rows)) == list(range(BIG))
    exe = _browser()
    url = (big / "index.html").as_uri()
    dom, wall = dump_dom(exe, url + "#status=passed&target=mujoco", tmp_path / "profile")
    assert wall < 20, wall  # generous: ~1 s on the idle 2-core guest, start-up included (benchmarks/README.md)
    drawn = _drawn(dom)
    expected = [i for i, r in enumerate(rows) if _number(r) % 6 == 1]
    assert [i for _, i in drawn] == expected[:PAGE]  # the first screenful of the matching rows, in order
    n = len(expected)
    assert n == sum(1 for i in range(BIG) if i % 6 == 1)
    assert _shown(dom) == f"{n} of {BIG} shown ({n} passed, 0 failed, 0 undefined, 0 error)"
    assert f'<button type="button" id="more">show {PAGE} more</button>' in dom
    assert f'<button type="button" id="all">show all {n}</button>' in dom
    # every failed row is a sim row in this sweep: failed and mujoco match none, failed and sim a sixth
    dom, _ = dump_dom(exe, url + "#status=failed&target=mujoco", tmp_path / "profile")
    assert _drawn(dom) == [] and _shown(dom).startswith(f"0 of {BIG} shown")
    dom, _ = dump_dom(exe, url + "#status=failed&target=sim", tmp_path / "profile")
    assert _shown(dom) == f"{n} of {BIG} shown (0 passed, {n} failed, 0 undefined, 0 error)"
    dom, _ = dump_dom(exe, url + "#q=CUP%20--%20123&feature=0", tmp_path / "profile")  # the text search, any case
    found = sorted(_number(rows[i]) for _, i in _drawn(dom))
    assert found and found == [i for i in range(BIG) if str(i).startswith("123") and i % 5 == 0]


def _margin(row: list[Any]) -> float:
    return float(row[8]) if row[8] is not None else float("nan")


def test_every_row_is_reachable_and_sorts_by_margin(report: Path, tmp_path: Path) -> None:
    exe = _browser()
    rows = _data(report)["rows"]
    dom, _ = probe_dom(exe, report / "index.html", tmp_path / "profile", SHOW_ALL)  # "show all" clicked
    assert [i for _, i in _drawn(dom)] == list(range(N))
    links = re.findall(r'<a href="(scenarios/[0-9a-f]{16}\.html)">', dom)
    assert links == [f"scenarios/{r[4]}.html" for r in rows]
    assert '<button type="button" id="all" hidden="">' in dom
    # by margin ascending, every row: the most violated first, ties in the report's order, those without one last
    dom, _ = probe_dom(exe, report / "index.html", tmp_path / "profile", SHOW_ALL, "#sort=margin")
    with_margin = sorted((i for i, r in enumerate(rows) if r[8] is not None), key=lambda i: (_margin(rows[i]), i))
    assert [i for _, i in _drawn(dom)] == with_margin + [i for i, r in enumerate(rows) if r[8] is None]
    assert '<th data-k="margin" tabindex="0" aria-sort="ascending">margin<span> ▲</span></th>' in dom
    cells = re.findall(r'<td class="num"( title="[^"]*")?>([^<]*)</td>', dom.split('<tbody id="rows">', 1)[1])
    first = rows[with_margin[0]]
    assert cells[0] == (f' title="margin {first[9]}"', first[8]) and first[9].endswith(" m")
    assert cells[2 * len(with_margin)] == ("", "")  # the first row without a margin: blank


# after the load: "show more" clicked twice
_MORE_TWICE = (
    "<script>window.addEventListener('load',function(){var b=document.getElementById('more');b.click();b.click();"
    "});</script>"
)


def test_10000_rows_page_on_in_the_chosen_order(big: Path, tmp_path: Path) -> None:
    exe = _browser()
    rows = _data(big)["rows"]
    dom, _ = probe_dom(exe, big / "index.html", tmp_path / "profile", _MORE_TWICE, "#sort=-margin")
    order = [i for _, i in _drawn(dom)]
    margins = [_margin(rows[i]) for i in order]
    assert len(order) == 3 * PAGE == len(set(order)) and margins == sorted(margins, reverse=True)
    assert margins[0] == max(_margin(r) for r in rows if r[8] is not None)
    assert f'<button type="button" id="more">show {PAGE} more</button>' in dom
    assert '<th data-k="margin" tabindex="0" aria-sort="descending">margin<span> ▼</span></th>' in dom
    dom, _ = dump_dom(exe, (big / "index.html").as_uri() + "#sort=-margin&status=error", tmp_path / "profile")
    assert [i for _, i in _drawn(dom)] == [i for i, r in enumerate(rows) if r[0] == 3][:PAGE]  # none: report order


class _Dom(HTMLParser):
    """The text of every cell of the drawn rows, and the start tags."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[str] = []
        self.cells: list[str] = []
        self.titles: list[str | None] = []  # each cell's tooltip
        self._in: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        if tag in ("td", "a"):
            self._in.append(tag)
            if tag == "td":
                self.cells.append("")
                self.titles.append(dict(attrs).get("title"))

    def handle_endtag(self, tag: str) -> None:
        if self._in and self._in[-1] == tag:
            self._in.pop()

    def handle_data(self, data: str) -> None:
        if self._in:
            self.cells[-1] += data


def test_chromium_draws_hostile_names_as_text(tmp_path: Path) -> None:
    exe = _browser()
    report = tmp_path / "hostile"
    write_reports(report, hostile_results(report, HOSTILE, PATH))
    dom, _ = dump_dom(exe, (report / "index.html").as_uri(), tmp_path / "profile")
    got = _Dom()
    got.feed(dom)
    got.close()
    assert got.tags.count("script") == 2  # the page's own: its rows and its script, nothing injected
    assert got.tags.count("tr") == 3 and got.tags.count("td") == 16  # the header, two rows of eight cells
    feature, world = f"features/{PATH_SHOWN}.feature", f"{PATH_SHOWN}.json"
    clause = f"{SHOWN}: {SHOWN} (measured {SHOWN}, bound {SHOWN})"
    assert got.cells[:8] == ["failed", f"{feature}:6", SHOWN, SHOWN, world, clause, "-0.25", "1.0 s"]
    assert got.titles[6] == f"margin -0.5 {SHOWN}" and got.titles.count(None) == 15
    assert got.cells[8:] == ["error", f"{feature}:9", SHOWN, SHOWN, world, SHOWN, "", "1.0 s"]
