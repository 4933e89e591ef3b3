"""`fs-ecu run` / `fs-ecu demo`: python-can config conventions, exit codes, --log, SIGTERM."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import pytest
import yaml

from fs_ecu.cli import build_parser, main
from fs_ecu.run import UsageError, bus_config
from fs_ecu.can.codec import FsCodec
from fs_ecu.model.config import load_config
from fs_ecu.ecu.states import EcuState

from ecu_helpers import Harness, config_with, linear_gap_table

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def clean_can_env(monkeypatch, tmp_path):
    """No CAN_* variables, no user python-can config file."""
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setattr(can, "rc", {})
    return tmp_path


def _run_args(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(["run", *argv])


# ----------------------------------------------------- python-can conventions
def test_bus_config_from_environment(clean_can_env, monkeypatch) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "envchan")
    cfg = bus_config(_run_args())
    assert cfg["interface"] == "virtual" and cfg["channel"] == "envchan"
    # the command line wins over the environment
    cfg = bus_config(_run_args("--channel", "clichan", "--bitrate", "250000"))
    assert cfg["channel"] == "clichan" and cfg["bitrate"] == 250000 and cfg["interface"] == "virtual"
    bus = can.Bus(**bus_config(_run_args()))
    try:
        assert bus.channel_info == "Virtual bus channel envchan"
    finally:
        bus.shutdown()


def test_bus_config_from_python_can_config_file(clean_can_env) -> None:
    ini = clean_can_env / "can.ini"
    ini.write_text("[default]\ninterface = virtual\nchannel = filechan\nbitrate = 500000\n"
                   "[other]\ninterface = virtual\nchannel = otherchan\n")
    cfg = bus_config(_run_args("--can-config", str(ini)))
    assert (cfg["interface"], cfg["channel"], cfg["bitrate"]) == ("virtual", "filechan", 500000)
    cfg = bus_config(_run_args("--can-config", str(ini), "--can-context", "other"))
    assert cfg["channel"] == "otherchan"
    # ~/.canrc is python-can's default location
    (clean_can_env / ".canrc").write_text("[default]\ninterface = virtual\nchannel = homechan\n")
    assert bus_config(_run_args())["channel"] == "homechan"


def test_bus_config_errors(clean_can_env) -> None:
    with pytest.raises(UsageError, match="no CAN interface"):
        bus_config(_run_args())
    with pytest.raises(UsageError, match="CAN interface"):
        bus_config(_run_args("--interface", "no_such_interface", "--channel", "x"))


def _run_and_collect(ch: str, argv: list[str]) -> tuple[int, list[can.Message]]:
    """`main(argv)` with a peer listening on virtual channel `ch`; (exit status, the frames it saw)."""
    peer = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    try:
        rc = main(argv)
        frames = []
        while (m := peer.recv(timeout=0)) is not None:
            frames.append(m)
    finally:
        peer.shutdown()
    return rc, frames


def test_run_with_environment_and_duration(clean_can_env, monkeypatch, capsys) -> None:
    ch = f"cli-env-{uuid.uuid4().hex}"
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", ch)
    t0 = time.monotonic()
    rc, frames = _run_and_collect(ch, ["run", "--duration", "0.5", "--table", "none", "--cmd-rate", "50"])
    elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 0 and f"running on virtual:{ch}" in err and "will not engage" in err
    assert 0.45 <= elapsed < 5.0
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=())
    dec = [codec.receive(m) for m in frames]
    assert all(dec) and codec.stats.rejected_total == 0
    cmds = [s for n, s in dec if n == "CRUISE_CMD"]
    assert 10 <= len(cmds) <= 30  # 0.5 s at 50 Hz (+ the final frame); slots skipped on a loaded host are not sent
    assert dec[-1][0] == "ECU_STATUS" and dec[-1][1]["STATE"] == EcuState.SHUTDOWN


@pytest.mark.parametrize("rate", [None, 50.0])
def test_run_at_another_rate_sets_the_certificate_aside_and_says_so(clean_can_env, capsys, rate) -> None:
    """paper's table is certified for T = 0.05 s: at 50 Hz `fs-ecu run` warns with both values and every
    ECU_STATUS carries OUTSIDE_CERTIFIED; at its own 20 Hz the certificate is used and nothing is flagged
    (no inputs arrive: stale inputs alone never set the bit)."""
    ch = f"cli-cert-{uuid.uuid4().hex}"
    extra = [] if rate is None else ["--cmd-rate", f"{rate:g}"]
    rc, frames = _run_and_collect(ch, ["run", "--interface", "virtual", "--channel", ch, "--config", "paper",
                                       "--duration", "0.35", *extra])
    err = capsys.readouterr().err
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=())
    faults = [int(s["FAULT"]) for n, s in (codec.receive(m) for m in frames) if n == "ECU_STATUS"]
    assert rc == 0 and len(faults) >= 2
    if rate is None:
        assert "certificate=used" in err and "warning" not in err
        assert not any(f & 0x400 for f in faults)
    else:
        assert "certificate=set-aside" in err
        warning = next(line for line in err.splitlines() if line.startswith("fs-ecu: warning:"))
        assert "running 0.02 s (ecu.cmd_rate_hz 50 Hz)" in warning and "certified T = 0.05 s" in warning
        assert all(f & 0x400 for f in faults)


# ------------------------------------------------------------- exit codes
def _bad_yaml(tmp_path: Path) -> Path:
    data = yaml.safe_load(Path(load_config("paper").source).read_text())
    data["ecu"]["max_jerk"] = -1
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("argv_fn, needle", [
    (lambda tp: ["--config", str(_bad_yaml(tp))], "ecu.max_jerk"),
    (lambda tp: ["--config", "no_such_profile"], "no such profile"),
    (lambda tp: ["--table", str(tp / "missing.npz")], "no such table file"),
    (lambda tp: ["--table", str(linear_gap_table(load_config("original_distance")).save(tp / "o.npz"))],
     "does not match"),
    (lambda tp: ["--cmd-rate", "500"], "cmd_rate_hz"),
    (lambda tp: ["--table", "none", "--log", str(tp / "x.unknownfmt")], "--log"),
    (lambda tp: ["--duration", "-1"], "--duration"),
    (lambda tp: ["--table", "none", "--interface", "no_such_interface"], "CAN interface"),
])
def test_invalid_input_exits_2_with_clear_message(tmp_path, capsys, argv_fn, needle) -> None:
    argv = ["run", "--interface", "virtual", "--channel", f"cli-bad-{uuid.uuid4().hex}", *argv_fn(tmp_path)]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and err.startswith("fs-ecu run: error: ") and "Traceback" not in err
    if "bad.yaml" in " ".join(argv):
        assert "bad.yaml" in err


def test_no_subcommand_prints_help_exit_2(capsys) -> None:
    assert main([]) == 2
    assert "run" in capsys.readouterr().err


def test_invalid_config_in_subprocess_no_traceback(tmp_path) -> None:
    proc = subprocess.run([sys.executable, "-m", "fs_ecu.cli", "run", "--interface", "virtual", "--channel", "x",
                           "--config", str(_bad_yaml(tmp_path))], capture_output=True, text=True, timeout=60,
                          cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "ecu.max_jerk" in proc.stderr


# ------------------------------------------------------------------ --log
@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".csv"])
def test_log_round_trip_all_rx_tx_frames(tmp_path, suffix) -> None:
    path = tmp_path / f"ecu{suffix}"
    h = Harness(config_with(), log=can.Logger(str(path)))
    sent = []
    orig = h.car_bus.send

    def record(msg, timeout=None):
        sent.append(msg)
        orig(msg, timeout)

    h.car_bus.send = record
    h.drive(1.0, gap=20.0, rel=-1.0, ego=10.0)
    h.close()  # node.shutdown(): final frames, log stopped (flushed)
    got = list(can.LogReader(str(path)))
    rx = [m for m in got if m.arbitration_id in (0x0C0, 0x0D0)]
    tx = [m for m in got if m.arbitration_id in (0x1A0, 0x1B0)]
    assert len(rx) == len(sent) and len(tx) == len(h.raw_out) and len(got) == len(rx) + len(tx)
    assert [bytes(m.data) for m in rx] == [bytes(m.data) for m in sent]
    assert [bytes(m.data) for m in tx] == [bytes(m.data) for m in h.raw_out]
    # one timebase: the node's `now` for RX and TX, in order
    ts = [m.timestamp for m in got]
    assert ts == sorted(ts) and ts[-1] == pytest.approx(1.001, abs=2e-3)
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=())
    decoded = [codec.receive(m) for m in tx]
    assert all(decoded) and decoded[-1][1]["STATE"] == EcuState.SHUTDOWN
    if suffix == ".asc":
        assert all(m.is_rx for m in rx) and not any(m.is_rx for m in tx)


# ---------------------------------------------------------------- SIGTERM
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_in_subprocess_exits_0_with_final_frame_in_log(tmp_path, sig) -> None:
    log = tmp_path / "run.asc"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fs_ecu.cli", "run", "--interface", "virtual", "--channel", "sigtest",
         "--table", "none", "--allow-unverified", "--log", str(log)],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT,
    )
    started = threading.Event()

    def watch() -> None:
        for line in proc.stderr:  # type: ignore[union-attr]  # Popen with stderr=PIPE: never None
            if "running on" in line:
                started.set()
                return

    threading.Thread(target=watch, daemon=True).start()
    try:
        assert started.wait(60), "fs-ecu run did not start"
        time.sleep(0.4)
        proc.send_signal(sig)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 0
    frames = list(can.LogReader(str(log)))
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=())
    dec = [codec.receive(m) for m in frames]
    assert all(dec) and codec.stats.rejected_total == 0
    cmds = [s for n, s in dec if n == "CRUISE_CMD"]
    assert len(cmds) >= 2
    assert cmds[-1]["ENGAGED"] == 0
    assert dec[-1] == ("ECU_STATUS", dec[-1][1]) and dec[-1][1]["STATE"] == EcuState.SHUTDOWN
    assert sum(1 for n, s in dec if n == "ECU_STATUS" and s["STATE"] == EcuState.SHUTDOWN) == 1


# ------------------------------------------------------------------- demo
def test_demo_prints_trace_and_plot(tmp_path, capsys) -> None:
    png = tmp_path / "demo.png"
    rc = main(["demo", "--seconds", "8", "--every", "1", "--plot", str(png)])
    out = capsys.readouterr().out
    assert rc == 0 and "ACTIVE" in out and "min gap" in out
    assert png.stat().st_size > 10_000
    lines = [ln for ln in out.splitlines() if ln[:5].strip().replace(".", "").isdigit()]
    assert len(lines) == 9


def test_demo_with_table_shows_guard(tmp_path, capsys) -> None:
    table = linear_gap_table(load_config("paper"), offset=20.0).save(tmp_path / "t.npz")
    rc = main(["demo", "--seconds", "8", "--every", "0.5", "--table", str(table)])
    out = capsys.readouterr().out
    assert rc == 0 and "NOMINAL" in out and "OVERRIDE" in out
    assert os.path.basename(str(table)) in out


def test_demo_at_another_rate_warns_that_the_certificate_is_set_aside(capsys) -> None:
    assert main(["demo", "--seconds", "1", "--cmd-rate", "50"]) == 0
    err = capsys.readouterr().err
    assert "fs-ecu: warning:" in err and "set aside" in err and "certified T = 0.05 s" in err
    assert main(["demo", "--seconds", "1"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_rx_filters_pass_only_our_inputs() -> None:
    from fs_ecu.model.config import load_config
    from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
    ch = f"cli-filt-{uuid.uuid4().hex}"
    filters = FsEcuInterface(load_config("paper")).can_filters()
    rx = can.Bus(interface="virtual", channel=ch, receive_own_messages=False, can_filters=filters)
    tx = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    try:
        for fid, ext in ((0x0C0, False), (0x0D0, False), (0x1A0, False), (0x0C0, True), (0x7FF, False)):
            tx.send(can.Message(arbitration_id=fid, data=bytes(8), is_extended_id=ext))
        got = []
        while (m := rx.recv(timeout=0.05)) is not None:
            got.append((m.arbitration_id, m.is_extended_id))
    finally:
        rx.shutdown()
        tx.shutdown()
    assert got == [(0x0C0, False), (0x0D0, False)]


def test_demo_cut_in_scenario(tmp_path, capsys) -> None:
    table = linear_gap_table(load_config("paper"), offset=25.0).save(tmp_path / "t.npz")
    rc = main(["demo", "--scenario", "cut-in", "--seconds", "6", "--every", "0.5", "--table", str(table)])
    out = capsys.readouterr().out
    assert rc == 0 and "NO_LEAD" in out and "OVERRIDE" in out and "guard overrides 1" in out


def test_bus_that_cannot_open_exits_1(capsys) -> None:
    # no such SocketCAN device (or no AF_CAN at all on this host): a clear one-line error, exit 1
    rc = main(["run", "--interface", "socketcan", "--channel", "fsecu_nonexist0", "--table", "none"])
    err = capsys.readouterr().err
    assert rc == 1 and "cannot open CAN bus" in err and "Traceback" not in err


def test_cut_in_demo_with_the_shipped_table_stays_verified_and_ends_engaged(capsys) -> None:
    # before the far-edge clamps the gap grew past the grid's +15 m/s rel_speed edge: UNVERIFIED,
    # FAIL_SAFE, the ego held at 6.9 m/s while the lead drove away
    rc = main(["demo", "--scenario", "cut-in", "--seconds", "40", "--every", "1"])
    out = capsys.readouterr().out
    rows = [ln.split() for ln in out.splitlines() if ln[:5].strip().replace(".", "").isdigit()]
    assert rc == 0 and "paper.npz" in out and rows
    assert not any("UNVERIFIED" in r or "FAIL_SAFE" in r for r in rows[3:])
    assert rows[-1][-1] == "ACTIVE" and rows[-1][5] == "1"      # ENGAGED
