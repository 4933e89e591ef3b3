"""Log decoding speed, measured in one run: fs-ecu as users meet it against a per-frame loop.

    python benchmarks/bench_decode.py [--frames 2000000] [--out bench_out] [--runs 3] [--cantools]
                                      [--profile NAME] [--log PATH] [--write-docs]

The log: ../shared/data/rav4_2017_tssp_60s.candump.log (98,800 frames) repeated, time-shifted, to
at least --frames frames (written once to --out); with --profile fs_ecu or without the shared data,
a synthetic fs_ecu log (real codec: CRC + counter checked) the same way. Measured back to back:

1. ``fs-ecu decode --help`` (a fresh interpreter: start-up and imports only); goal <= 0.25 s;
2. the CLI, ``fs-ecu decode LOG -o OUT.csv -q`` (after one warm-up run that lets Python cache bytecode) (start-up, imports, read, checks, decode, time
   series, CSV and JSON written);
3. the per-frame loop as a script: ``can.LogReader`` + ``db.decode_message`` for every frame whose
   ID is in the DBC (no checks, no time series, nothing written), its start-up included;
   goal: the CLI >= 10x faster;
4. the library call ``decode_log(LOG, profile=...)`` in this process; goal >= 4 M frames/s;
5. with --cantools: the ``cantools decode`` CLI, log on stdin.

Wall times are the best of --runs (the loop: one run; it is the slow one); CPU times (user + sys of
the process or child) are given beside them, as the machine may be shared (load average printed).
Results go to OUT/bench_decode.json; --write-docs also rewrites the figures between the
``<!-- bench_decode -->`` markers in README.md and docs/log_decoding.md (nothing else is touched);
``--write-docs --from-json OUT/bench_decode.json`` writes them from an earlier run without measuring.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SHARED_LOG = ROOT.parent / "shared" / "data" / "rav4_2017_tssp_60s.candump.log"
DOCS = (ROOT / "README.md", ROOT / "docs" / "log_decoding.md")
BEGIN, END = "<!-- bench_decode:begin -->", "<!-- bench_decode:end -->"

# A frame whose length is not its layout's (real logs have them: opendbc's TRACK_B is 6 bytes, the
# 2017 car sends some with 4) raises DecodeError; an analyst's loop skips it, as fs-ecu rejects it.
LOOP = """
import sys, can
from cantools.database import DecodeError
from fs_ecu.logs.decode import get_profile
db = get_profile(sys.argv[2]).db   # the profile's layouts (the Toyota ones come from opendbc)
known = {m.frame_id for m in db.messages}
n = 0
for msg in can.LogReader(sys.argv[1]):
    if msg.arbitration_id in known:
        try:
            db.decode_message(msg.arbitration_id, msg.data)
        except DecodeError:
            pass
        n += 1
print(n)
"""


def make_log(src: Path, min_frames: int, out: Path) -> int:
    """`src` repeated (time-shifted) until it holds at least `min_frames` frames; returns the count."""
    lines = src.read_bytes().splitlines()
    t = [float(ln[1:ln.index(b")")]) for ln in lines]
    span = t[-1] - t[0] + 0.001
    repeat = max(1, -(-min_frames // len(lines)))
    with open(out, "wb") as fh:
        for r in range(repeat):
            off = r * span
            fh.write(b"".join(b"(%.6f)%s\n" % (ts + off, ln[ln.index(b")") + 1:]) for ln, ts in zip(lines, t)))
    return repeat * len(lines)


def synthetic_fs_log(out: Path, seconds: float) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from decode_helpers import fs_drive, write_log

    write_log(fs_drive(duration=seconds, corrupt=False).messages, out)


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_child(cmd: list[str], runs: int, **kw) -> tuple[float, float, subprocess.CompletedProcess]:
    """(best wall s, CPU s of that run, the last result) of a subprocess."""
    best = (float("inf"), 0.0)
    res = None
    for _ in range(runs):
        c0, t0 = _child_cpu(), time.perf_counter()
        res = subprocess.run(cmd, check=True, capture_output=True, **kw)
        wall, cpu = time.perf_counter() - t0, _child_cpu() - c0
        best = min(best, (wall, cpu))
    return best[0], best[1], res


def run_here(fn: Callable[[], object], runs: int) -> tuple[float, float, object]:
    best = (float("inf"), 0.0)
    out = None
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best[0], best[1], out


def fs_ecu_cmd() -> list[str]:
    exe = shutil.which("fs-ecu", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "fs_ecu.cli"]


def measure(args: argparse.Namespace, out: Path) -> dict:
    if args.log:
        src, profile = args.log, args.profile or "toyota_rav4_tssp"
    elif SHARED_LOG.is_file() and args.profile in (None, "toyota_rav4_tssp"):
        src, profile = SHARED_LOG, "toyota_rav4_tssp"
    else:
        src, profile = out / "synthetic.log", args.profile or "fs_ecu"
        synthetic_fs_log(src, 120.0)
    log = out / f"bench_{args.frames // 1000}k.log"
    frames = make_log(src, args.frames, log)
    # as users meet it: Python caches the modules' bytecode (a session may disable that; the warm-up writes it)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    res: dict = {
        "log": src.name, "frames": frames, "log_mb": round(log.stat().st_size / 1e6, 1), "profile": profile,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs", "python": platform.python_version(),
        "load_before": [round(x, 2) for x in os.getloadavg()],
    }
    cli = fs_ecu_cmd()
    warm = out / "warmup.log"
    make_log(src, 1, warm)
    run_child(cli + ["decode", str(warm), "-o", str(out / "warmup.csv"), "--profile", profile, "-q"], 1, env=env)
    w, c, _ = run_child(cli + ["decode", "--help"], max(5, args.runs), env=env)
    res["help"] = {"wall_s": round(w, 3), "cpu_s": round(c, 3)}
    print(f"fs-ecu decode --help:                    {w:7.3f} s  (CPU {c:.3f} s)   goal <= 0.25 s", flush=True)
    w, c, _ = run_child(cli + ["decode", str(log), "-o", str(out / "cli.csv"), "--profile", profile, "-q"],
                        args.runs, env=env)
    res["cli"] = {"wall_s": round(w, 3), "cpu_s": round(c, 3), "frames_per_s": round(frames / w)}
    print(f"fs-ecu decode (CLI, start-up included):  {w:7.3f} s  (CPU {c:.3f} s)  {frames / w:12,.0f} frames/s",
          flush=True)
    w, c, r = run_child([sys.executable, "-c", LOOP, str(log), profile], 1, env=env, text=True)
    res["loop"] = {"wall_s": round(w, 3), "cpu_s": round(c, 3), "frames_per_s": round(frames / w),
                   "decoded": int(r.stdout.strip())}
    print(f"per-frame LogReader + decode_message:    {w:7.3f} s  (CPU {c:.3f} s)  {frames / w:12,.0f} frames/s",
          flush=True)

    from fs_ecu.logs.decode import decode_log

    w, c, r = run_here(lambda: decode_log(log, profile=profile, keep=False), args.runs)
    res["library"] = {"wall_s": round(w, 3), "cpu_s": round(c, 3), "frames_per_s": round(frames / w),
                      "frames_per_cpu_s": round(frames / c), "rows": r.meta["rows"],
                      "rejected": r.meta["rejected_total"]}
    print(f"decode_log (library, in process):        {w:7.3f} s  (CPU {c:.3f} s)  {frames / w:12,.0f} frames/s",
          flush=True)
    if args.cantools:
        from fs_ecu.logs.decode import get_profile

        dbc_file = out / f"{profile}.dbc"   # the profile's layouts as a file (the Toyota ones are generated;
        # opendbc's have overlapping signals that cantools only loads with --no-strict, as fs-ecu does)
        dbc_file.write_text(get_profile(profile).db.as_dbc_string(), encoding="utf-8")
        with open(log, "rb") as fin:
            w, c, _ = run_child([sys.executable, "-m", "cantools", "decode", "-s", "--no-strict", str(dbc_file)], 1, stdin=fin)
        res["cantools_cli"] = {"wall_s": round(w, 3), "cpu_s": round(c, 3), "frames_per_s": round(frames / w)}
        print(f"cantools decode CLI (stdin):             {w:7.3f} s  (CPU {c:.3f} s)", flush=True)
    res["ratio_cli_vs_loop"] = round(res["loop"]["wall_s"] / res["cli"]["wall_s"], 1)
    res["ratio_cli_vs_loop_cpu"] = round(res["loop"]["cpu_s"] / res["cli"]["cpu_s"], 1)
    res["load_after"] = [round(x, 2) for x in os.getloadavg()]
    return res


def docs_block(res: dict) -> str:
    """The figures as written into README.md and docs/log_decoding.md."""
    f = res["frames"]
    lines = [
        BEGIN,
        f"`python benchmarks/bench_decode.py --write-docs` ({f:,} frames, {res['log_mb']} MB: `{res['log']}` "
        f"repeated, profile `{res['profile']}`; {res['machine']}, load average {res['load_before'][0]:.1f} "
        f"before and {res['load_after'][0]:.1f} after; one run, back to back):",
        "",
        "| what | wall | CPU | frames/s (wall) | goal |",
        "| --- | ---: | ---: | ---: | --- |",
        f"| `fs-ecu decode --help` | {res['help']['wall_s']:.3f} s | {res['help']['cpu_s']:.3f} s | | <= 0.25 s |",
        f"| `fs-ecu decode LOG -o out.csv` (CLI, start-up included) | {res['cli']['wall_s']:.2f} s | "
        f"{res['cli']['cpu_s']:.2f} s | {res['cli']['frames_per_s']:,} | |",
        f"| per-frame `can.LogReader` + `decode_message` script | {res['loop']['wall_s']:.2f} s | "
        f"{res['loop']['cpu_s']:.2f} s | {res['loop']['frames_per_s']:,} | |",
        f"| **CLI vs the loop** | **{res['ratio_cli_vs_loop']}x** | {res['ratio_cli_vs_loop_cpu']}x | | >= 10x |",
        f"| `decode_log` (library, in process) | {res['library']['wall_s']:.3f} s | {res['library']['cpu_s']:.3f} s | "
        f"**{res['library']['frames_per_s']:,}** ({res['library']['frames_per_cpu_s']:,} per CPU s) | >= 4,000,000 |",
    ]
    if "cantools_cli" in res:
        c = res["cantools_cli"]
        lines.append(f"| `cantools decode` CLI, log on stdin | {c['wall_s']:.2f} s | {c['cpu_s']:.2f} s | "
                     f"{c['frames_per_s']:,} | |")
    lines.append(END)
    return "\n".join(lines)


def write_docs(res: dict) -> list[Path]:
    """Replace the text between the markers in each doc; a doc without markers is left alone."""
    block = docs_block(res)
    done = []
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        a, b = text.find(BEGIN), text.find(END)
        if a < 0 or b < a:
            print(f"warning: {doc.relative_to(ROOT)} has no {BEGIN} ... {END} markers; not changed")
            continue
        doc.write_text(text[:a] + block + text[b + len(END):], encoding="utf-8")
        done.append(doc)
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=2_000_000, help="at least this many frames (default 2,000,000)")
    ap.add_argument("--log", type=Path, default=None, help="source log to repeat (default: the shared RAV4 log)")
    ap.add_argument("--profile", default=None, help="default: toyota_rav4_tssp for the shared log, else fs_ecu")
    ap.add_argument("--runs", type=int, default=3, help="best of N for the CLI and the library (default 3)")
    ap.add_argument("--out", type=Path, default=Path("bench_out"), help="output folder (default ./bench_out)")
    ap.add_argument("--cantools", action="store_true", help="also time the cantools decode CLI (slow)")
    ap.add_argument("--write-docs", action="store_true", help="write the figures into README.md and docs/")
    ap.add_argument("--from-json", type=Path, default=None,
                    help="no measuring: take the figures of an earlier run's bench_decode.json (with --write-docs)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    res = json.loads(args.from_json.read_text()) if args.from_json else measure(args, args.out)
    print(f"CLI vs per-frame loop: {res['ratio_cli_vs_loop']}x wall, {res['ratio_cli_vs_loop_cpu']}x CPU (goal >= 10x); "
          f"library {res['library']['frames_per_s']:,} frames/s wall, {res['library']['frames_per_cpu_s']:,} per CPU s "
          f"(goal >= 4,000,000); load average {res['load_before']} -> {res['load_after']}")
    if not args.from_json:
        (args.out / "bench_decode.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"results: {args.out / 'bench_decode.json'}")
    if args.write_docs:
        for doc in write_docs(res):
            print(f"wrote the figures into {doc.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
