"""Helpers for the CLI failure-path tests: one-line errors, untouched files, a real SIGINT."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def checksums(folder: Path) -> dict[str, str]:
    """sha256 and mode of every file below `folder` (relative names), to show nothing changed."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest() + oct(p.stat().st_mode)
    return out


def assert_one_line(err: str, prefix: str, needle: str = "") -> None:
    """Exactly one non-empty line on stderr, with the program's prefix and no traceback."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    assert lines[0].startswith(prefix), lines[0]
    assert "Traceback" not in err
    assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"


def run_module(module: str, *args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    """`python -m module args...` as a user runs the console script."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env={**os.environ, "PYTHONPATH": str(ROOT)})


def interrupt(module: str, *args: str, cwd: Path, ready: str, timeout: float = 120,
              sig: int = signal.SIGINT, group: bool = False) -> tuple[int, str]:
    """Start the command, wait for a stderr line containing `ready` (it is working), send `sig`.

    `group`: to the whole process group, as a terminal's Ctrl-C reaches the workers a command started.

    Returns (exit status, every stderr line after `ready`).
    """
    # SIGINT back to its default in the child: a test runner started in the background of a
    # non-interactive shell inherits SIGINT ignored, and Python then installs no KeyboardInterrupt
    # handler, so the signal under test would be dropped (rc 0) whatever the CLI does.
    proc = subprocess.Popen([sys.executable, "-m", module, *args], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), start_new_session=group)
    assert proc.stderr is not None
    deadline = time.monotonic() + timeout
    seen = []
    try:
        buf = ""
        while ready not in buf:
            ch = proc.stderr.read(1)   # progress bars end lines with \r, not \n: read by character
            if not ch:
                raise AssertionError(f"ended before {ready!r}: rc {proc.wait()}, stderr {''.join(seen)!r}")
            seen.append(ch)
            buf = (buf + ch)[-400:]
            if time.monotonic() > deadline:
                raise AssertionError(f"no {ready!r} within {timeout} s: {''.join(seen)[-400:]!r}")
        time.sleep(0.3)
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        rest = proc.stderr.read()
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            if group:
                os.killpg(proc.pid, signal.SIGKILL)
            else:
                proc.kill()
            proc.wait()
    return rc, rest


def assert_interrupted(rc: int, rest: str, prefix: str, *, terminated: bool = False) -> str:
    """Exit 130 (SIGTERM: 143) and, after the progress output, one line saying so; no traceback. Returns it."""
    word = "terminated (SIGTERM)" if terminated else "interrupted (Ctrl-C)"
    assert rc == (143 if terminated else 130), (rc, rest)
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    tail = [ln for ln in rest.replace("\r", "\n").splitlines() if ln.strip()]
    assert tail and tail[-1].startswith(prefix) and word in tail[-1], tail
    assert sum(word in ln for ln in tail) == 1, tail
    return tail[-1]
