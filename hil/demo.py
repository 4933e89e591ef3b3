"""`fs-ecu demo`: a built-in HIL scenario against the real ECU on python-can's virtual bus (simulated clock).

The demo is a replay like any other (:func:`hil.harness.run_replay`): the scenario is a synthetic
drive (:func:`hil.synthetic.demo_drive`, a scripted lead and an IDM driver), the car is the HIL's
vehicle side and plant, and the ECU is the same EcuNode that `fs-ecu run` uses. It lives here, not
in fs_ecu.ecu, because it plays the car (and plots), which the ECU runtime must not depend on.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from fs_ecu.cli_paths import check_figure_file
from fs_ecu.cli_runner import UsageError
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.states import EcuState
from fs_ecu.run import add_common, info, prepare
from fs_ecu.model.config import EcuConfig
from fs_ecu.plots import save_figure

from .harness import EcuSetup, ReplayOptions, ReplayResult, certificate_note, run_replay
from .synthetic import DEMO_SCENARIOS, demo_drive
from .vehicle_side import PeriodError, sensor_periods

__all__ = ["register", "cmd_demo", "SCENARIOS"]

SCENARIOS = DEMO_SCENARIOS
TICKS = (0.01, 0.005, 0.002, 0.001)   # s: the first that holds every ECU period a whole number of times


def register(subparsers: Any) -> None:
    demo = subparsers.add_parser(
        "demo", help="scripted lead-braking run on the virtual bus, printing a trace",
        description="A built-in HIL scenario on python-can's virtual bus under a simulated clock: a "
                    "scripted lead (cruise, hard braking, recovery) and the vehicle model as the plant; "
                    "the ECU is the same EcuNode that `run` uses.",
    )
    add_common(demo)
    demo.add_argument("--scenario", choices=sorted(SCENARIOS), default="braking",
                      help="scripted lead: braking (default) or cut-in")
    demo.add_argument("--seconds", type=float, default=16.0, help="simulated duration (default 16)")
    demo.add_argument("--every", type=float, default=0.5, help="trace line interval in s (default 0.5)")
    demo.add_argument("--plot", metavar="PNG", default=None, help="also write a matplotlib PNG of the run")
    demo.set_defaults(func=cmd_demo)


def _tick(config: EcuConfig) -> float:
    for dt in TICKS:
        try:
            sensor_periods(config, dt)
            return dt
        except PeriodError:
            continue
    raise UsageError(f"--cmd-rate {config.ecu.cmd_rate_hz:g}: no simulation tick of {TICKS} s divides every ECU period")


def cmd_demo(args: argparse.Namespace) -> int:
    """`fs-ecu demo`: the scenario replayed in lockstep on the virtual bus; prints a trace."""
    if not (math.isfinite(args.seconds) and 0 < args.seconds <= 600):
        raise UsageError(f"--seconds must be in (0, 600], got {args.seconds}")
    if args.plot:
        check_figure_file(args.plot, "--plot")
    config, table = prepare(args)
    allow = args.allow_unverified or table is None
    if table is None and not args.allow_unverified:
        info("no safety table for this profile yet: demo runs unverified (GUARD_STATE=DISABLED)")
    note = "no table" if table is None else f"guard table {table.source}"
    cert_note, warn = certificate_note(config, table)
    if warn:
        info("warning: " + cert_note)
    setup = EcuSetup(config, table, allow, note)
    dt = _tick(config)
    drive = demo_drive(args.scenario, args.seconds)
    print(f"fs-ecu demo: profile={config.name} table={'none' if table is None else table.source} "
          f"cmd={config.ecu.cmd_rate_hz:g} Hz; scenario {args.scenario}: {SCENARIOS[args.scenario]}")
    res = run_replay(drive, setup, ReplayOptions(dt=dt), label="demo")
    _print_trace(res, max(1, round(args.every / dt)))
    tr, st = res.trace, res.ecu_stats
    min_gap = float(np.nanmin(tr["gap"])) if np.isfinite(tr["gap"]).any() else math.inf
    if min_gap <= 0.0:
        print("COLLISION in the simulation (gap reached 0)")
    print(f"min gap {min_gap:.2f} m; engaged {st['core']['engaged_cycles']}/{st['core']['cycles']} command cycles; "
          f"guard overrides {st['core']['overrides']}; frames rejected {res.frames['to_ecu']['rejected_total']}")
    if args.plot:
        _plot_demo(res, args.plot, f"{config.name}, {args.scenario}")
        print(f"plot: {args.plot}")
    return 0


def _name(enum: type, value: int) -> str:
    return enum(value).name if value >= 0 else "-"


def _print_trace(res: ReplayResult, every: int) -> None:
    """One line every `every` ticks: what the car saw of the lead, and what the ECU said."""
    tr = res.trace
    print(f"{'t[s]':>5} {'lead':>6} {'ego':>6} {'gap':>6} {'cmd':>6} eng reg {'guard':<10} {'V[m]':>7} state")

    def num(x: float) -> str:
        return f"{x:6.2f}" if math.isfinite(x) else f"{'-':>6}"

    for k in range(0, tr["t"].size, every):
        present = bool(tr["present"][k])
        lead, gap = (num(tr["lead_v"][k]), num(tr["gap"][k])) if present else (f"{'-':>6}", f"{'-':>6}")
        value = tr["guard_value"][k]
        print(f"{tr['t'][k]:5.2f} {lead} {tr['v'][k]:6.2f} {gap} {num(tr['v_cmd'][k])} "
              f"{int(tr['engaged'][k]):>3} {int(tr['region'][k]):>3} {_name(GuardState, int(tr['guard_state'][k])):<10} "
              f"{value if math.isfinite(value) else math.nan:7.2f} {_name(EcuState, int(tr['ecu_state'][k]))}")


def _plot_demo(res: ReplayResult, path: str, name: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = res.trace
    t = tr["t"]
    lead_v = np.where(tr["present"].astype(bool), tr["lead_v"], np.nan)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax1.plot(t, lead_v, label="lead speed")
    ax1.plot(t, tr["v"], label="ego speed")
    ax1.plot(t, tr["v_cmd"], "--", label="SPEED_CMD")
    top = max(1.0, float(np.nanmax(np.concatenate([lead_v, tr["v"]]))))
    ax1.fill_between(t, 0, tr["engaged"].astype(float) * top, color="g", alpha=0.08, label="ENGAGED")
    ax1.set_ylabel("m/s")
    ax1.legend(loc="upper right")
    ax1.set_title(f"fs-ecu demo ({name}): ECU on the virtual bus, simulated clock")
    ax2.plot(t, tr["gap"], color="k", label="gap")
    ax2.set_ylabel("gap [m]")
    ax2.set_xlabel("t [s]")
    ax3 = ax2.twinx()
    ax3.step(t, tr["guard_state"], where="post", color="tab:red", alpha=0.6, label="GUARD_STATE")
    ax3.set_yticks(range(len(GuardState)), [g.name for g in GuardState])
    ax2.legend(loc="upper left")
    fig.tight_layout()
    save_figure(fig, path)
