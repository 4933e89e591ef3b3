"""Log decoding speed: fs-ecu's vectorized decoder vs cantools, on the same candump log.

    python benchmarks/bench_decode.py [--log PATH] [--repeat N] [--profile NAME] [--no-cli]

Default log: ../shared/data/rav4_2017_tssp_60s.candump.log (98,800 frames) repeated --repeat
times (time-shifted) into a temp file; with --profile fs_ecu or without the shared data, a
synthetic 120 s fs_ecu log (real codec: CRC + counter checked) repeated the same way.
Three ways to decode every frame of the profile's DBC:

1. ours: ``decode_log`` (read + checks + decode + time series), the whole pipeline;
2. per-frame loop: ``can.LogReader`` + ``db.decode_message`` for each frame whose ID is in the DBC
   (no checks, no time series: a lower bound on a naive decoder's work);
3. the ``cantools decode`` CLI fed the log on stdin (as documented for candump logs), output to
   /dev/null; includes its interpreter start-up (printed separately).

Prints frames/s and the ratios; the goal is ours >= 10x the per-frame loop. Timings are the best
of --runs runs (the machine may be shared: load average printed).
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import can  # noqa: E402
import numpy as np  # noqa: E402

from fs_ecu.logs.decode import get_profile  # noqa: E402
from fs_ecu.logs.decode import decode_log  # noqa: E402

SHARED_LOG = ROOT.parent / "shared" / "data" / "rav4_2017_tssp_60s.candump.log"


def make_log(src: Path, repeat: int, out: Path) -> int:
    lines = src.read_bytes().splitlines()
    t = [float(ln[1:ln.index(b")")]) for ln in lines]
    span = t[-1] - t[0] + 0.001
    n = 0
    with open(out, "wb") as fh:
        for r in range(repeat):
            off = r * span
            for ln, ts in zip(lines, t):
                fh.write(b"(%.6f)%s\n" % (ts + off, ln[ln.index(b")") + 1:]))
                n += 1
    return n


def synthetic_fs_log(out: Path, seconds: float) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from decode_helpers import fs_drive, write_log

    write_log(fs_drive(duration=seconds, corrupt=False).messages, out)


def best(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    tmp = Path(tempfile.mkdtemp(prefix="bench_decode_"))
    try:
        return run(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run(tmp: Path) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=3, help="copies of the log, time-shifted (default 3)")
    ap.add_argument("--profile", default=None, help="default: toyota_rav4_tssp for the shared log, else fs_ecu")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--no-cli", action="store_true", help="skip the (slow) cantools decode CLI")
    ap.add_argument("--no-loop", action="store_true", help="skip the per-frame loop (for very large --repeat)")
    args = ap.parse_args()

    src = args.log or (SHARED_LOG if SHARED_LOG.is_file() and args.profile in (None, "toyota_rav4_tssp") else None)
    if src is None:
        src = tmp / "synthetic.log"
        synthetic_fs_log(src, 120.0)
        profile = args.profile or "fs_ecu"
    else:
        profile = args.profile or "toyota_rav4_tssp"
    log = tmp / "bench.log"
    frames = make_log(src, max(1, args.repeat), log)
    db = get_profile(profile).db   # the Toyota layouts come from opendbc (fs_ecu.can.opendbc_dbc)
    known = {m.frame_id for m in db.messages}

    print(f"log: {src} x{args.repeat} = {frames:,} frames ({log.stat().st_size / 1e6:.1f} MB), profile {profile}")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} (shared machine: figures are indicative); "
          f"Python {platform.python_version()}, numpy {np.__version__}, python-can {can.__version__}")

    res = {}
    t_ours = best(lambda: res.__setitem__("r", decode_log(log, profile=profile, keep=False)), args.runs)
    r = res["r"]
    print(f"ours (decode_log, full pipeline):     {t_ours:8.3f} s  {frames / t_ours:12,.0f} frames/s"
          f"   ({r.meta['rows']} rows, {sum(r.meta['accepted'].values()):,} frames decoded, "
          f"{r.meta['rejected_total']} rejected)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak RSS of this process so far: {rss:.0f} MiB (log file {log.stat().st_size / 2**20:.0f} MiB; "
          f"decoding streams {r.meta.get('rows')} rows in blocks of 4 MiB)")
    if args.no_loop:
        return 0

    def loop() -> None:
        n = 0
        for msg in can.LogReader(str(log)):
            if msg.arbitration_id in known:
                db.decode_message(msg.arbitration_id, msg.data)
                n += 1
        res["loop_n"] = n

    t_loop = best(loop, max(1, args.runs - 1))
    print(f"per-frame LogReader + decode_message: {t_loop:8.3f} s  {frames / t_loop:12,.0f} frames/s"
          f"   ({res['loop_n']:,} frames decoded)")
    print(f"  ratio ours / per-frame loop: {t_loop / t_ours:6.1f}x   (goal >= 10x)")

    if not args.no_cli:
        cmd = [sys.executable, "-m", "cantools", "decode", "-s", str(dbc)]
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cantools", "--version"], check=True, capture_output=True)
        t_start = time.perf_counter() - t0
        t0 = time.perf_counter()
        with open(log, "rb") as fin:
            subprocess.run(cmd, stdin=fin, stdout=subprocess.DEVNULL, check=True)
        t_cli = time.perf_counter() - t0
        print(f"cantools decode CLI (stdin, -s):      {t_cli:8.3f} s  {frames / t_cli:12,.0f} frames/s"
              f"   (of which ~{t_start:.2f} s interpreter start-up)")
        print(f"  ratio ours / cantools CLI:   {t_cli / t_ours:6.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
