"""Size and render time of a sweep's report (issue 25 item 2): a synthetic sweep of N scenarios.

Writes the reports of N synthetic JobResults (5 features, the three targets, two worlds, every status, a
decisive clause with measured vs bound and its margin, four steps; ``--signals K``: K of them with a signals.npz
of a 10 s, 1 kHz run) with :func:`exsce.bdd.run.report.write_reports`, then prints index.html's size, the report
folder's size per scenario, the time to write the reports and, with Chromium installed, the wall time of a
headless screenshot of index.html, wall and CPU time (start-up included; the start-up alone is measured on an
empty page), the wall time of ``--dump-dom`` (start-up included: until the page is loaded and its first rows
drawn), the time the page itself reports from navigation to laid out (``performance.now()``) and the time it
takes to draw every row ("show all").

```sh
python benchmarks/report_bench.py -n 1000 -n 10000 --signals 20
```
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

STATUSES = ("passed", "passed", "passed", "failed", "undefined", "error")
TARGETS = ("sim", "mujoco", "kinova_gen3")


def synthetic_results(report: Path, n: int, with_signals: int = 0) -> list[dict[str, Any]]:
    """``n`` JobResults of a synthetic sweep in ``report``; the first ``with_signals`` get a signals.npz."""
    from exsce.bdd.run.evidence import SIGNALS_FILE, decimation, write_signals

    out = []
    for i in range(n):
        status = STATUSES[i % len(STATUSES)]
        key = f"{i:016x}"
        feature = report / "features" / f"story_{i % 5}.feature"
        clause = {
            "hook": "is_near",
            "status": "failed" if status == "failed" else ("undefined" if status == "undefined" else "passed"),
            "message": f"end-frame distance to k:cup-{i} 0.{i % 97:02d} m at t = 4.200 s, bound ≤ 0.02 m",
            "measured": 0.01 + (i % 97) / 100,
            "bound": 0.02,
            "signals": ["ee_dist"],
            "window": [3.0, 10.0],
        }
        record: dict[str, Any] = {
            "target": TARGETS[i % 3],
            "events": {"run-start": 0.0, "k:evt-reach-start": 3.0, "k:evt-reach-end": 8.5, "run-end": 10.0},
            "clauses": [clause] if status != "error" else [],
            "artifacts": {},
            "build": {},
            "notes": [],
        }
        if status in ("passed", "failed"):  # the decisive clause's margin: positive holds, negative is violated
            margin = (1 + i % 89) * (1e-3 if status == "passed" else -1e-3)
            record.update(margin=margin, margin_norm=margin / clause["bound"], margin_unit="m", margin_clause=0)
        work = report / "work" / key
        if i < with_signals:
            t = np.arange(10001) * 1e-3
            idx = decimation(len(t))
            dec = {f"{p}_joint_{j}": np.sin(t[idx] * (j + 1) + i) for p in ("q", "qd", "tau") for j in range(1, 8)}
            dec.update({f"ee_{a}": np.cos(t[idx] + k) * 0.5 for k, a in enumerate("xyz")})
            full = {"ee_dist": 0.4 * np.exp(-t / 3) + 0.01}
            write_signals(work / SIGNALS_FILE, t, idx, dec, full)
            record["signals_file"] = SIGNALS_FILE
        out.append(
            {
                "job": {
                    "feature": str(feature),
                    "line": 6 + 7 * (i // 15),
                    "scenario": f"k:reach the cup -- {i}",
                    "target": TARGETS[i % 3],
                    "binding": str(report / "k.run.json"),
                    "world": str(report / "worlds" / f"kitchen_{i % 2 + 1}.world.json"),
                    "work_dir": str(work),
                    "cache_dir": str(report / "cache"),
                    "port": 0,
                    "timeout_s": 600.0,
                },
                "key": key,
                "status": status,
                "reason": "" if status == "passed" else f"is_near: {clause['message']}",
                "steps": [
                    {"keyword": "Given", "text": '"k:gen3" is at "k:cfg-home"', "status": "passed", "message": ""},
                    {"keyword": "When", "text": '"k:gen3" reaches "k:cup"', "status": "passed", "message": ""},
                    {"keyword": "Then", "text": '"k:gen3" is near "k:cup"', "status": status, "message": ""},
                    {"keyword": "And", "text": '"k:gen3" moves safely', "status": "passed", "message": ""},
                ],
                "record": record,
                "duration_s": round(1.0 + (i % 13) * 0.37, 3),
            }
        )
    return out


def chromium() -> str | None:
    """The headless browser, if one is installed."""
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


def browser_command(exe: str, profile: Path, *args: str) -> list[str]:
    """A headless Chromium run with a throw-away profile (``--no-sandbox``: tests may run as root)."""
    return [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        *args,
    ]


def screenshot(exe: str, page: str, png: Path, profile: Path, size: str = "1280,1600") -> tuple[float, float]:
    """Screenshot ``page`` (a URL) into ``png``; returns the wall time and the CPU time (user + system, the
    browser's processes) in seconds: on a loaded machine the CPU time is the steadier figure."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        browser_command(exe, profile, f"--screenshot={png}", f"--window-size={size}", page),
        check=True,
        capture_output=True,
        timeout=600,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def dump_dom(exe: str, url: str, profile: Path) -> tuple[str, float]:
    """The DOM of ``url`` once loaded and its scripts run (``--dump-dom``), and the wall time that took (the
    browser's start-up included)."""
    t0 = time.perf_counter()
    dom = subprocess.run(
        browser_command(exe, profile, "--dump-dom", url),
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    ).stdout
    return dom, time.perf_counter() - t0


_PROBE = (
    "<script>window.addEventListener('load',function(){document.body.offsetHeight;"
    "document.title='probe '+performance.now().toFixed(0);});</script>"
)
# after the load: "show all" clicked, every row drawn and laid out, the milliseconds that took
SHOW_ALL = (
    "<script>window.addEventListener('load',function(){var t=performance.now();"
    "document.getElementById('all').click();document.body.offsetHeight;"
    "document.title='probe '+(performance.now()-t).toFixed(0);});</script>"
)


def probe_dom(exe: str, index: Path, profile: Path, probe: str = _PROBE, fragment: str = "") -> tuple[str, float]:
    """The DOM of a copy of ``index`` with ``probe`` (a script) at its end, read back with ``--dump-dom``, and the
    milliseconds the probe wrote in the page's title (NaN when it did not)."""
    copy = index.with_name("probe.html")
    copy.write_text(index.read_text(encoding="utf-8").replace("</body>", probe + "</body>"), encoding="utf-8")
    try:
        dom, _ = dump_dom(exe, copy.as_uri() + fragment, profile)
    finally:
        copy.unlink()
    found = re.search(r"<title>probe (\d+)</title>", dom)
    return dom, float(found.group(1)) if found else float("nan")


def in_page_ms(exe: str, index: Path, profile: Path) -> float:
    """Milliseconds from navigation to the loaded page laid out (its own script run, the first rows drawn),
    measured in the page (a probe script at its end)."""
    return probe_dom(exe, index, profile)[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, action="append", help="scenarios (repeatable; default 1000 and 10000)")
    ap.add_argument("--signals", type=int, default=20, help="scenarios with a signals.npz (default 20)")
    args = ap.parse_args(argv)
    from exsce.bdd.run.report import write_reports

    exe = chromium()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        startup = None
        if exe:
            (root / "empty.html").write_text("<!DOCTYPE html><title>x</title>")
            runs = [screenshot(exe, (root / "empty.html").as_uri(), root / "e.png", root / "profile") for _ in range(3)]
            startup = min(runs)
            print(f"chromium start-up (empty page screenshot): {startup[0]:.2f} s wall, {startup[1]:.2f} s CPU")
        for n in args.n or [1000, 10000]:
            report = root / f"r{n}"
            results = synthetic_results(report, n, min(args.signals, n))
            t0 = time.perf_counter()
            write_reports(report, results)
            wrote = time.perf_counter() - t0
            index = (report / "index.html").stat().st_size
            pages = sorted((report / "scenarios").glob("*.html"))
            with_npz = [p for p in pages if (report / "work" / p.stem / "signals.npz").is_file()]
            per = [p.stat().st_size + (report / "work" / p.stem / "signals.npz").stat().st_size for p in with_npz]
            row: dict[str, Any] = {
                "scenarios": n,
                "index_bytes": index,
                "write_reports_s": round(wrote, 2),
                "page_bytes_median": int(np.median([p.stat().st_size for p in pages])),
                "page_plus_npz_bytes_max": max(per) if per else None,
            }
            if exe:
                wall, cpu = screenshot(exe, (report / "index.html").as_uri(), root / f"s{n}.png", root / "profile")
                row["screenshot_wall_s"] = round(wall, 2)
                row["screenshot_cpu_s"] = round(cpu, 2)
                row["cpu_s_minus_startup"] = round(cpu - (startup[1] if startup else 0.0), 2)
                row["dump_dom_wall_s"] = round(dump_dom(exe, (report / "index.html").as_uri(), root / "profile")[1], 2)
                row["in_page_load_ms"] = in_page_ms(exe, report / "index.html", root / "profile")
                row["in_page_show_all_ms"] = probe_dom(exe, report / "index.html", root / "profile", SHOW_ALL)[1]
            print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
