"""Benchmark: the full kinova_gen3 HIL chain's cycle rate and round-trip latency.

C gen3_hold (SLCAN over a pty it creates) ⇄ exsce-hil bridge (python-can) ⇄ zenoh on
127.0.0.1 ⇄ exsce-hil mock (lock-step numpy dynamics). The round trip is measured in the C
process from sending a cycle's command to the complete feedback of that frame id.

Usage (from the repository root)::

    python benchmarks/hil_chain.py [--cycles 5000] [--rates 0,1000] [--repeats 2] [--zenoh-mode client]

``--rates``: 0 = free running, otherwise paced with an absolute clock at that rate (Hz).
Prints one line per run and a summary; ``--json FILE`` also writes the raw results.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from exsce.hil.cli import stop_process
from exsce.hil.zconf import write_credentials

REPO = Path(__file__).resolve().parents[1]
HIL = [sys.executable, "-m", "exsce.hil.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def build(tmp: Path) -> Path:
    b = tmp / "build"
    subprocess.run(
        ["cmake", "-S", str(REPO / "targets" / "kinova_gen3"), "-B", str(b), "-DCMAKE_BUILD_TYPE=Release"],
        check=True,
        capture_output=True,
    )
    subprocess.run(["cmake", "--build", str(b), "--target", "gen3_hold"], check=True, capture_output=True)
    return b / "gen3_hold"


def wait_for(path: Path, needle: str, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and needle in path.read_text():
            return
        if proc.poll() is not None:
            raise RuntimeError(f"{proc.args} exited: {path.read_text() if path.exists() else ''}")
        time.sleep(0.05)
    raise RuntimeError(f"{proc.args} not ready")


def run_once(hold: Path, tmp: Path, cycles: int, rate: float, zmode: str) -> dict:
    port = free_port()
    procs: list[subprocess.Popen] = []
    creds_dir = tmp / f"creds-{port}"
    creds_dir.mkdir(mode=0o700)
    auth = ["--auth-file", str(write_credentials(creds_dir))]  # authenticated, as `exsce-hil up` runs
    try:
        mock_log = tmp / "mock.log"
        with open(mock_log, "w") as out:
            mock = subprocess.Popen(
                [
                    *HIL,
                    "mock",
                    "--listen",
                    f"tcp/127.0.0.1:{port}",
                    "--gravity-compensated",
                    "--watchdog-ms",
                    "5000",
                    *auth,
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        procs.append(mock)
        wait_for(mock_log, "ready", mock)
        link = tmp / "tty"
        hold_out = tmp / "hold.json"
        timing = ["--rate-hz", str(rate), "--watchdog-ms", "5000", "--connect-timeout-ms", "30000"]
        with open(hold_out, "w") as out:
            c = subprocess.Popen(
                [str(hold), "--transport", "slcan-pty", "--device", str(link), "--cycles", str(cycles), *timing],
                stdout=out,
                stderr=subprocess.DEVNULL,
            )
        procs.append(c)
        while not link.is_symlink():
            if c.poll() is not None:
                raise RuntimeError("gen3_hold exited early")
            time.sleep(0.02)
        bridge_log = tmp / "bridge.log"
        with open(bridge_log, "w") as out:
            bridge = subprocess.Popen(
                [
                    *HIL,
                    "bridge",
                    "--device",
                    str(link),
                    "--connect",
                    f"tcp/127.0.0.1:{port}",
                    "--zenoh-mode",
                    zmode,
                    *auth,
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        procs.append(bridge)
        if c.wait(600) != 0:
            raise RuntimeError(f"gen3_hold failed: {hold_out.read_text()}")
        return json.loads(hold_out.read_text().strip().splitlines()[-1])
    finally:
        for p in reversed(procs):
            stop_process(p)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=5000)
    ap.add_argument("--rates", default="0,1000", help="comma-separated; 0 = free running")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--zenoh-mode", choices=("client", "peer"), default="client", help="the bridge's session mode")
    ap.add_argument("--json", type=Path, help="write the raw results here")
    args = ap.parse_args()
    if not shutil.which("cmake"):
        print("cmake is needed", file=sys.stderr)
        return 2
    rates = [float(r) for r in args.rates.split(",")]
    results = []
    with tempfile.TemporaryDirectory(prefix="exsce-hil-bench-") as d:
        tmp = Path(d)
        hold = build(tmp)
        cpu = platform.processor() or platform.machine()
        print(f"machine: {platform.platform()}, {cpu}, python {sys.version.split()[0]}")
        for rate in rates:
            for rep in range(args.repeats):
                r = run_once(hold, tmp, args.cycles, rate, args.zenoh_mode)
                s = r["stats"]
                row = {
                    "rate_target_hz": rate,
                    "repeat": rep,
                    "cycles": r["cycles_run"],
                    "rate_hz": r["rate_hz"],
                    "rtt_median_us": r["rtt_median_us"],
                    "rtt_p99_us": r["rtt_p99_us"],
                    "rtt_max_us": s["rtt_max_us"],
                    "retransmits": s["retransmits"],
                }
                results.append(row)
                label = "free-running" if rate == 0 else f"paced {rate:.0f} Hz"
                print(
                    f"{label:>14}  run {rep}: {row['cycles']} cycles at {row['rate_hz']:7.0f} Hz;"
                    f" RTT median {row['rtt_median_us']:7.1f} us, p99 {row['rtt_p99_us']:7.1f} us,"
                    f" max {row['rtt_max_us']:8.1f} us; retransmits {row['retransmits']}"
                )
    for rate in rates:
        rows = [r for r in results if r["rate_target_hz"] == rate]
        label = "free-running" if rate == 0 else f"paced {rate:.0f} Hz"
        print(
            f"summary {label}: rate {statistics.median(r['rate_hz'] for r in rows):.0f} Hz,"
            f" RTT median {statistics.median(r['rtt_median_us'] for r in rows):.1f} us,"
            f" p99 {statistics.median(r['rtt_p99_us'] for r in rows):.1f} us (median over {len(rows)} runs)"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
