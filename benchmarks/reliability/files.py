"""File cases: damaged safety tables, invalid configs, and a log that survives SIGKILL.

* tables: missing, truncated at many lengths, a bit flipped at many offsets,
  built for another config (hash mismatch), meta edited. ``SafetyTable.load``
  and ``load_guard_table`` must raise ``TableError`` or (a flip in zip padding
  or a timestamp) return the very same table; ``fs-ecu run --table BAD`` must
  exit non-zero with a one-line message and no traceback.
* configs: every key of the paper profile with a wrong type, an out-of-range
  value or deleted, plus random byte damage of the YAML text. ``load_config``
  must raise ``ConfigError`` naming the file and the key, or return a valid
  config (a deleted key takes its documented default; these are counted).
* SIGKILL: ``fs-ecu run --interface virtual --log FILE`` in a subprocess,
  killed with SIGKILL mid-run; the log, read back with python-can, must hold
  the frames up to the kill, with consecutive alive counters.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import can
import numpy as np
import yaml

from fs_ecu.can.codec import FsCodec
from fs_ecu.model.config import ConfigError, load_config
from fs_ecu.ecu.guard import load_guard_table
from fs_ecu.model.table import SafetyTable, TableError

from .common import CaseResult, stand_in_table

__all__ = ["table_cases", "config_cases", "sigkill_case", "cli_table_case"]


def _same(a: SafetyTable, b: SafetyTable) -> bool:
    return (all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("gap", "rel_speed", "ego_speed", "value"))
            and a.meta == b.meta)


def _try_load(path: Path, config: Any, original: SafetyTable) -> str | None:
    """None if the outcome is acceptable, else what went wrong."""
    for loader in ("load", "guard"):
        try:
            t = SafetyTable.load(path) if loader == "load" else load_guard_table(config, str(path))
        except TableError as exc:
            if str(path) not in str(exc):
                return f"{loader}: TableError without the file name: {exc}"
            continue
        except Exception as exc:  # anything else escaping is a bug
            return f"{loader}: {type(exc).__name__}: {exc}"
        if t is None or not _same(t, original):
            return f"{loader}: a damaged table was accepted with different content"
    return None


def table_cases(n_flips: int = 400, seed: int = 0, work: str | None = None) -> CaseResult:
    config = load_config("paper")
    rng = random.Random(seed)
    examples: list[str] = []
    tried = violations = identical = 0
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        good = Path(tmp) / "good.npz"
        original = stand_in_table(config)
        original.save(good)
        original = SafetyTable.load(good)
        blob = good.read_bytes()
        bad = Path(tmp) / "bad.npz"

        def check(data: bytes | None, what: str) -> None:
            nonlocal tried, violations, identical
            tried += 1
            if data is None:
                bad.unlink(missing_ok=True)
            else:
                bad.write_bytes(data)
            problem = _try_load(bad, config, original)
            if problem is not None:
                violations += 1
                if len(examples) < 10:
                    examples.append(f"{what}: {problem}")
            elif data is not None:
                try:
                    SafetyTable.load(bad)
                    identical += 1
                except TableError:
                    pass

        check(None, "missing file")
        for n in sorted({0, 1, 4, 21, 22, 100, len(blob) // 2, len(blob) - 22, len(blob) - 1,
                         *(rng.randrange(len(blob)) for _ in range(30))}):
            check(blob[:n], f"truncated to {n} bytes")
        for _ in range(n_flips):
            pos = rng.randrange(len(blob))
            d = bytearray(blob)
            d[pos] ^= 1 << rng.randrange(8)
            check(bytes(d), f"bit flip at byte {pos}")
        check(rng.randbytes(len(blob)), "random bytes")
        check(b"PK\x03\x04" + rng.randbytes(200), "zip header then garbage")
        # from another config: the hash cannot match the running one
        other = stand_in_table(load_config("original_distance"))
        other_path = Path(tmp) / "other.npz"
        other.save(other_path)
        tried += 1
        try:
            load_guard_table(config, str(other_path))
            violations += 1
            examples.append("a table of another config was accepted")
        except TableError as exc:
            if "params_sha256" not in str(exc):
                violations += 1
                examples.append(f"hash mismatch message does not say so: {exc}")
        except Exception as exc:
            violations += 1
            examples.append(f"other config: {type(exc).__name__}: {exc}")
        # meta edited (controller r) without re-hashing
        edited = copy.deepcopy(original.meta)
        edited["controller"]["r"] = 35.0
        tried += 1
        with np.load(good) as npz:
            arrays = {k: npz[k] for k in npz.files}
        import json
        arrays["meta"] = np.array(json.dumps(edited))
        edited_path = Path(tmp) / "edited.npz"
        np.savez_compressed(edited_path, **arrays)
        try:
            SafetyTable.load(edited_path)
            violations += 1
            examples.append("a table with edited meta was accepted")
        except TableError:
            pass
        except Exception as exc:
            violations += 1
            examples.append(f"edited meta: {type(exc).__name__}: {exc}")
    return CaseResult("files: safety table damaged", tried, violations, lost=None,
                      note=f"{identical} flips hit bytes that do not matter (same table loaded); "
                           "the rest refused with TableError",
                      examples=examples)


def _run_cli(argv: list[str]) -> tuple[int | None, str, str | None]:
    """fs-ecu in-process: (exit code, stderr, escaped exception)."""
    from fs_ecu.cli import main
    err = io.StringIO()
    out = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(argv)
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    except BaseException as exc:  # a traceback would have reached the user
        return None, err.getvalue(), f"{type(exc).__name__}: {exc}"
    return rc, err.getvalue(), None


def cli_table_case(subprocess_check: bool = True, work: str | None = None) -> CaseResult:
    """`fs-ecu run --table BAD`: non-zero exit, one message, no traceback (in-process and one subprocess)."""
    config = load_config("paper")
    examples: list[str] = []
    tried = violations = 0
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        good = Path(tmp) / "good.npz"
        stand_in_table(config).save(good)
        blob = good.read_bytes()
        variants = {"missing": None, "truncated": blob[: len(blob) // 2],
                    "bit-flipped": blob[:200] + bytes([blob[200] ^ 0x10]) + blob[201:]}
        paths = {}
        for name, data in variants.items():
            p = Path(tmp) / f"{name}.npz"
            if data is not None:
                p.write_bytes(data)
            paths[name] = p
        other = Path(tmp) / "other_config.npz"
        stand_in_table(load_config("original_distance")).save(other)
        paths["other config"] = other
        for name, p in paths.items():
            tried += 1
            argv = ["run", "--interface", "virtual", "--channel", f"rel-{uuid.uuid4().hex[:8]}",
                    "--table", str(p), "--duration", "0.2"]
            rc, err, escaped = _run_cli(argv)
            if escaped is not None or rc in (0, None) or "Traceback" in err or "error" not in err:
                violations += 1
                examples.append(f"table {name}: rc={rc} escaped={escaped} stderr={err.strip()[:200]!r}")
        if subprocess_check:
            tried += 1
            proc = subprocess.run([sys.executable, "-m", "fs_ecu.cli", "run", "--interface", "virtual",
                                   "--channel", "rel-sub", "--table", str(paths["truncated"]), "--duration", "0.2"],
                                  capture_output=True, text=True, timeout=120)
            if proc.returncode == 0 or "Traceback" in proc.stderr or "invalid safety table" not in proc.stderr:
                violations += 1
                examples.append(f"subprocess: rc={proc.returncode} stderr={proc.stderr.strip()[:300]!r}")
    return CaseResult("files: fs-ecu run --table BAD", tried, violations, lost=None,
                      note="exit 2, one 'fs-ecu run: error: invalid safety table: ...' line, no traceback",
                      examples=examples)


# ------------------------------------------------------------------ configs
_WRONG_TYPES: tuple[Any, ...] = ("abc", [1, 2], {"x": 1}, None, True, "")
_BAD_NUMBERS: tuple[Any, ...] = (-1e9, 1e9, float("nan"), float("inf"), -1, 0)


def _leaves(d: Any, prefix: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _leaves(v, prefix + (k,))
    else:
        out.append(prefix)
    return out


def _set(d: dict, path: tuple, value: Any) -> None:
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _get(d: dict, path: tuple) -> Any:
    for k in path:
        d = d[k]
    return d


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _wrong_type(key: str, base: Any, value: Any) -> bool:
    """Would accepting `value` for `key` be accepting a wrong type? (free-text labels excepted)"""
    if key == "description" or (key in ("guard.table", "guard.fallback_table") and value is None):
        return False
    if _is_number(base):
        return not _is_number(value)
    if isinstance(base, str):
        return not isinstance(value, str)
    if isinstance(base, list):
        return not isinstance(value, list)
    return False


def _delete(d: dict, path: tuple) -> None:
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]


def config_cases(n_text: int = 300, seed: int = 0, work: str | None = None) -> CaseResult:
    base_path = Path(load_config("paper").source)
    base = yaml.safe_load(base_path.read_text())
    rng = random.Random(seed)
    examples: list[str] = []
    tried = violations = defaulted = accepted = 0
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        target = Path(tmp) / "bad_config.yaml"

        def check(text: str, what: str, key: str | None, deleted: bool = False, wrong_type: bool = False) -> None:
            nonlocal tried, violations, defaulted, accepted
            tried += 1
            target.write_text(text)
            try:
                load_config(str(target))
            except ConfigError as exc:
                msg = str(exc)
                if str(target) not in msg or (key is not None and key.split(".")[-1] not in msg):
                    violations += 1
                    if len(examples) < 10:
                        examples.append(f"{what}: ConfigError does not name the file/key: {msg}")
                return
            except Exception as exc:
                violations += 1
                if len(examples) < 10:
                    examples.append(f"{what}: {type(exc).__name__}: {exc}")
                return
            if deleted:
                defaulted += 1
            elif wrong_type:
                violations += 1
                if len(examples) < 10:
                    examples.append(f"{what}: a value of the wrong type was accepted")
            else:
                accepted += 1

        for path in _leaves(base):
            key = ".".join(map(str, path))
            for value in _WRONG_TYPES + _BAD_NUMBERS:
                d = copy.deepcopy(base)
                _set(d, path, value)
                check(yaml.safe_dump(d), f"{key}={value!r}", key, wrong_type=_wrong_type(key, _get(base, path), value))
            d = copy.deepcopy(base)
            _delete(d, path)
            check(yaml.safe_dump(d), f"{key} deleted", key, deleted=True)
        for block in [k for k, v in base.items() if isinstance(v, dict)]:
            d = copy.deepcopy(base)
            d[block]["no_such_key"] = 1
            check(yaml.safe_dump(d), f"{block}.no_such_key", "no_such_key")
            d = copy.deepcopy(base)
            d[block] = [1, 2, 3]
            check(yaml.safe_dump(d), f"{block} as a list", block)
        text = base_path.read_text()
        for s in ("", "[1, 2]", "just a string", "\x00\xff", "a: [", "controller: !!python/object:os.system {}"):
            check(s, f"text {s!r}", None)
        for _ in range(n_text):
            t = bytearray(text.encode())
            for _ in range(rng.randint(1, 4)):
                op = rng.random()
                pos = rng.randrange(len(t))
                if op < 0.4:
                    t[pos] = rng.randrange(32, 127)
                elif op < 0.7:
                    del t[pos: pos + rng.randint(1, 20)]
                else:
                    t[pos:pos] = bytes(rng.choice(b" :-[]{}#\n'\"0123456789.e") for _ in range(rng.randint(1, 5)))
            check(t.decode("utf-8", "replace"), "random text damage", None)
    return CaseResult("files: config invalid", tried, violations, lost=None,
                      note=f"{defaulted} deleted keys took their documented default; {accepted} mutations were "
                           "values of the right type inside the validated bounds; refusals name file and key",
                      examples=examples)


# ------------------------------------------------------------------ SIGKILL
def sigkill_case(suffixes: tuple[str, ...] = (".log", ".asc"), run_s: float = 1.5,
                 work: str | None = None) -> CaseResult:
    """Kill `fs-ecu run --log` with SIGKILL; the log must be readable up to the kill."""
    examples: list[str] = []
    violations = 0
    lost_total = 0
    details: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        for suffix in suffixes:
            log = Path(tmp) / f"killed{suffix}"
            cmd = [sys.executable, "-m", "fs_ecu.cli", "run", "--interface", "virtual", "--channel",
                   f"kill-{uuid.uuid4().hex[:8]}", "--allow-unverified", "--log", str(log)]
            proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
            try:
                line = proc.stderr.readline()   # "fs-ecu: running on ..." once the loop starts
                if "running" not in line:
                    raise RuntimeError(f"fs-ecu did not start: {line!r}")
                t_start = time.time()
                time.sleep(run_s)
                t_kill = time.time()
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=30)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
                proc.stderr.close()
            codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=())
            n = 0
            first_ts, last_ts = math.inf, -math.inf
            try:
                for msg in can.LogReader(str(log)):
                    n += 1
                    first_ts, last_ts = min(first_ts, msg.timestamp), max(last_ts, msg.timestamp)
                    codec.receive(msg)
            except Exception as exc:
                violations += 1
                examples.append(f"{suffix}: unreadable after SIGKILL at frame {n}: {type(exc).__name__}: {exc}")
            expected = int((t_kill - t_start) * 30)    # 20 Hz CRUISE_CMD + 10 Hz ECU_STATUS
            rejected = sum(codec.stats.rejected.values())
            # .asc keeps times relative to the file start: compare spans, not epochs
            missing_tail = (t_kill - t_start) - (last_ts - first_ts) if n else math.inf
            details[suffix] = {"frames": n, "expected_about": expected, "rejected_on_readback": rejected,
                               "last_frame_before_kill_s": round(max(missing_tail, 0.0), 3)}
            if n < 0.8 * expected or missing_tail > 0.5:
                violations += 1
                lost_total += max(expected - n, 0)
                examples.append(f"{suffix}: {n} frames read back of about {expected} sent before the kill; "
                                f"the last {missing_tail:.2f} s are missing")
            if rejected:
                violations += 1
                examples.append(f"{suffix}: {rejected} frames of the read-back log fail CRC/counter checks")
    return CaseResult("files: log after SIGKILL", len(suffixes), violations, lost=lost_total,
                      note="; ".join(f"{s}: {d['frames']} frames, last {d['last_frame_before_kill_s']} s "
                                     "before the kill" for s, d in details.items()),
                      details=details, examples=examples)
