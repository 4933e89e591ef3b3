"""``python -m hil.vcan [options] [--] CMD...``: run CMD with a SocketCAN vcan0 up.

Exit status: CMD's own; 77 with a ``hil.vcan: skipped: <reason>`` line when vcan0 cannot be
had here (``--strict``: 1 instead); 124 when CMD ran past ``--timeout``; 125 when the runner
itself failed after the VM had started.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import provision, runner
from .provision import Unavailable, log


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m hil.vcan",
        description="Run CMD with SocketCAN vcan0 up: on the host when it can create vcan, "
                    "else inside a throwaway QEMU VM (host / shared read-only, writes discarded).",
        epilog="environment: FS_ECU_VCAN_CACHE (cache dir), FS_ECU_VCAN_NO_INSTALL=1, "
               "FS_ECU_VCAN_CPUS, FS_ECU_VCAN_MEM (1024M), FS_ECU_VCAN_ACCEL (tcg|kvm). See docs/socketcan.md.")
    p.add_argument("--mode", choices=("auto", "host", "vm"), default=os.environ.get("FS_ECU_VCAN_MODE_REQUEST", "auto"),
                   help="auto (default): host if it can have vcan0, else VM")
    p.add_argument("--timeout", type=float, default=900.0, metavar="S",
                   help="kill CMD (and the VM) after S seconds, exit 124 (default 900)")
    p.add_argument("--boot-timeout", type=float, default=240.0, metavar="S",
                   help="give up (skip) when the VM has not booted after S seconds (default 240)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 instead of 77 when vcan0 cannot be had")
    p.add_argument("--skip-reason-file", type=Path, metavar="FILE",
                   help="on a skip, also write the reason to FILE (for CI scripts)")
    p.add_argument("--prepare", action="store_true",
                   help="only install/download/build what the VM needs, then exit")
    p.add_argument("cmd", nargs=argparse.REMAINDER, help="the command (put -- before it)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd and not args.prepare:
        _parser().error("no command given (usage: python -m hil.vcan [options] -- CMD...)")
    try:
        if args.prepare:
            tools, kernel, initrd = runner.prepare_vm()
            log(f"ready: qemu {tools.qemu}, kernel {kernel.version}, initramfs {initrd} "
                f"(cache {provision.cache_dir()})")
            return 0
        return runner.run(cmd, args.mode, args.timeout, args.boot_timeout)
    except Unavailable as exc:
        reason = " ".join(str(exc).split("\n", 1)[0].split())
        detail = str(exc).split("\n", 1)[1] if "\n" in str(exc) else ""
        if detail:
            print(detail, file=sys.stderr)
        if args.skip_reason_file:
            args.skip_reason_file.write_text(reason + "\n")
        if args.strict:
            log(f"FAILED (--strict): vcan0 unavailable: {reason}")
            return 1
        log(f"skipped: {reason}")
        return runner.EXIT_SKIPPED
    except KeyboardInterrupt:
        log("interrupted; VM stopped")
        return 130


if __name__ == "__main__":
    sys.exit(main())
