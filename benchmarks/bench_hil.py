"""HIL replay speed: simulated seconds per wall second, lockstep, the real EcuNode on the virtual bus.

    python benchmarks/bench_hil.py [--drive PATH|NAME] [--rates 20,50] [--profile paper]
    python benchmarks/bench_hil.py --profile paper_lag --lag 0.4 --dead-time 0.1 --rates 20
                                   # the 4-D certificate in use (the car inside its interval)

Default drive: the 28-minute 2020-07-08 drive from ../shared/data (the
target: at most 60 s wall per replay); without ../shared the built-in
``demo`` drive. Prints, per CRUISE_CMD rate: wall and CPU seconds, simulated
seconds per wall second, frames per second through the bus, and the ratio to
the 60 s target.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hil.drives import load_drive  # noqa: E402
from hil.harness import ReplayOptions, resolve_ecu, run_replay  # noqa: E402
from hil.lead import LeadTrajectory  # noqa: E402

REAL = ROOT.parent / "shared" / "data" / "rav4_drive_2020-07-08_1hz.csv"
TARGET_WALL_S = 60.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drive", default=str(REAL) if REAL.is_file() else "demo")
    ap.add_argument("--rates", default="20,50", help="CRUISE_CMD rates in Hz, comma-separated")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--lag", type=float, default=None, help="the car's actuator lag (s; default: the vehicle's)")
    ap.add_argument("--dead-time", type=float, default=0.0, help="the car's dead time (s)")
    args = ap.parse_args()
    options = ReplayOptions(lag_s=args.lag, dead_time_s=args.dead_time)
    drive = load_drive(args.drive)
    t0 = time.perf_counter()
    lead = LeadTrajectory(drive)
    print(f"drive {drive.name}: {drive.duration:.0f} s simulated, {drive.t.size} samples; "
          f"lead reconstruction {time.perf_counter() - t0:.2f} s")
    print(f"{'cmd Hz':>7} {'wall s':>8} {'cpu s':>8} {'sim/wall':>9} {'sim/cpu':>8} {'frames/s':>9} "
          f"{'frames':>8} {'vs 60 s':>8}  certificate")
    for rate in (float(r) for r in args.rates.split(",")):
        setup = resolve_ecu(args.profile, cmd_rate_hz=rate)
        c0 = time.process_time()
        res = run_replay(drive, setup, options, lead=lead)
        cpu = time.process_time() - c0
        frames = res.frames["sent"]
        assert res.frames["lost"] == 0, res.frames
        print(f"{rate:7.0f} {res.wall_s:8.2f} {cpu:8.2f} {res.sim_s / res.wall_s:9.1f} {res.sim_s / cpu:8.1f} "
              f"{frames / res.wall_s:9.0f} {frames:8d} {TARGET_WALL_S / res.wall_s:7.2f}x  "
              f"{res.setup['certificate']}")   # another rate than the certificate's T: set aside, said here
    print(f"(ratio 'vs 60 s' > 1: within the {TARGET_WALL_S:.0f} s wall budget; "
          f"{setup.table_note})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
