"""`python -m hil.panda_safety LOG [...]`: a CAN log through panda's own safety code, the verdict as JSON.

Exit 0 when panda blocked nothing, found no invalid RX frame and saw no relay malfunction, 1 when
it did, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys

import can

from fs_ecu.model.errors import FsEcuError
from hil.panda_safety import PandaSafety, judge_log, tx_ids


def _ids(text: str) -> set[int]:
    try:
        return {int(x, 0) for x in text.split(",") if x.strip()}
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of IDs: {text!r} (e.g. 0x343,0x2E4)") from None


def _bus_map(text: str) -> dict[str, int]:
    out = {}
    for part in text.split(","):
        name, sep, bus = part.partition("=")
        if not sep or not bus.strip().isdigit():
            raise argparse.ArgumentTypeError(f"not CHANNEL=BUS: {part!r} (e.g. can0=0,can1=1)")
        out[name.strip()] = int(bus)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.panda_safety", description=__doc__.splitlines()[0])
    ap.add_argument("log", help="a python-can log (ASC, BLF, candump, ...): channel = panda's bus")
    ap.add_argument("--platform", required=True,
                    help="the opendbc platform whose panda setup to use (a CAR name of opendbc/car/<brand>/values.py)")
    ap.add_argument("--tx-ids", type=_ids, default=None,
                    help="the ECU's IDs, for a log that does not record direction (default: is_rx False = ECU)")
    ap.add_argument("--bus-map", type=_bus_map, default=None, help="channel names to panda buses, e.g. can0=0,can1=1")
    args = ap.parse_args(argv)
    try:
        panda = PandaSafety.for_platform(args.platform)
        reader = can.LogReader(args.log)
        verdict = judge_log(reader, panda, bus_of=args.bus_map,
                            is_tx=tx_ids(args.tx_ids) if args.tx_ids is not None else None)
    except (FsEcuError, OSError, ValueError) as exc:
        print(f"python -m hil.panda_safety: {exc}", file=sys.stderr)
        return 2
    json.dump(verdict.as_dict(), sys.stdout, indent=1)
    print()
    clean = verdict.blocked_total == 0 and verdict.invalid_rx_total == 0 and not verdict.relay_malfunction
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
