"""panda's own safety code (opendbc's C, built by hil.panda_safety) judging real Toyota frames.

The frames are packed by opendbc's CANPacker (tests/panda_helpers.py) or recorded from the RAV4
HIL; panda is set up as openpilot sets it up for a TSS2 RAV4 with openpilot longitudinal.
"""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import can
import pytest

from hil.panda_safety import (LogJudge, LogVerdict, PandaSafety, PandaSafetyError, PandaSafetyUnavailable, build,
                              bus_by_channel, judge_log, openpilot_safety, tx_ids, verdicts)
from panda_helpers import ACC_HZ, PLATFORM, car_log, panda_or_skip, record_hil_log

ENGAGE_S = 3.0


def _judge(**scene) -> LogVerdict:
    return judge_log(car_log(**scene), panda_or_skip())


def _acc(accel: float, t: float = 0.0) -> can.Message:
    from opendbc.can.packer import CANPacker
    addr, data, _ = CANPacker("toyota_nodsu_pt_generated").make_can_msg(
        "ACC_CONTROL", 0, {"ACCEL_CMD": accel, "PERMIT_BRAKING": 1, "ACC_TYPE": 1})
    return can.Message(timestamp=t, arbitration_id=addr, data=data, is_extended_id=False, channel=0, is_rx=False)


# --------------------------------------------------------------------------- setup
def test_the_rav4s_param_is_openpilots() -> None:
    """TSS2 RAV4, openpilot longitudinal: EPS factor 73 %, no ALT_BRAKE / STOCK_LONGITUDINAL / LTA / SECOC."""
    from opendbc.car.toyota.values import CAR, EPS_SCALE, ToyotaSafetyFlags

    cfg = openpilot_safety(PLATFORM)
    assert (cfg.mode_name, cfg.mode) == ("toyota", 2)
    assert cfg.param & 0xFF == EPS_SCALE[CAR.TOYOTA_RAV4_TSS2] == 73
    assert cfg.param & ~0xFF == 0, [f for f in ToyotaSafetyFlags if cfg.param & f]
    # a radar-ACC RAV4 (2022) keeps the stock longitudinal unless alpha long is on
    assert openpilot_safety("TOYOTA_RAV4_TSS2_2022").param & ToyotaSafetyFlags.STOCK_LONGITUDINAL
    assert not openpilot_safety("TOYOTA_RAV4_TSS2_2022", alpha_long=True).param & ToyotaSafetyFlags.STOCK_LONGITUDINAL


def test_the_param_reaches_panda() -> None:
    """Under STOCK_LONGITUDINAL panda refuses any ACC_CONTROL that is not a cancel; with 73 it sends it."""
    from opendbc.car.toyota.values import ToyotaSafetyFlags

    base = panda_or_skip()
    stock = PandaSafety("toyota", base.config.param | ToyotaSafetyFlags.STOCK_LONGITUDINAL)
    assert base.tx(_acc(0.0)) and not stock.tx(_acc(0.0))


def test_two_pandas_keep_their_own_state() -> None:
    a, b = panda_or_skip(), panda_or_skip()
    judge_log(car_log(tracks_bus=0), a)
    assert a.relay_malfunction and not b.relay_malfunction
    assert b.tx(_acc(0.0)) and not a.tx(_acc(0.0))


# ------------------------------------------------------------ (a) the relay check
def test_0x191_on_bus_0_is_a_relay_malfunction_and_blocks_every_later_tx() -> None:
    """The radar's TRACK_B_1 is 0x191 = STEERING_LTA: on panda's bus 0 it reads as the stock camera's
    LTA frame reaching the car past the harness, so panda stops sending anything."""
    v = _judge(tracks_bus=0)
    assert v.relay_malfunction and v.relay_malfunction_frame == (0, 0x191)
    # panda waits out its relay's 1 s transition (mode age > 1 tick): the first 0x191 after that
    assert v.relay_malfunction_at == 2.0
    tx_after = sum(1 for m in car_log(tracks_bus=0) if not m.is_rx and m.timestamp >= 2.0)
    assert v.blocked == {0x343: tx_after} and tx_after == round(4 * ACC_HZ) + 1
    assert all(t >= 2.0 for t, *_ in v.first_blocked)
    assert v.invalid_rx_total == 0


def test_the_relay_test_fails_without_panda_s_relay_check(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A mutant: opendbc's headers with the relay check's one call taken out. The relay test must fail on it."""
    try:
        root = build.opendbc_root()
    except PandaSafetyUnavailable as exc:
        pytest.skip(str(exc))
    mutant = tmp_path / "root"
    shutil.copytree(root / "opendbc" / "safety", mutant / "opendbc" / "safety",
                    ignore=shutil.ignore_patterns("tests", "*.py", "__pycache__"))
    header = mutant / "opendbc" / "safety" / "safety.h"
    call = "stock_ecu_check((m->addr == addr) && (m->bus == msg->bus));"
    assert header.read_text().count(call) == 1, "panda's relay check moved: update this mutant"
    header.write_text(header.read_text().replace(call, "(void)m;"))
    monkeypatch.setattr(build, "opendbc_root", lambda: mutant)
    monkeypatch.setenv("FS_ECU_PANDA_CACHE", str(tmp_path / "cache"))
    with pytest.raises(AssertionError):
        test_0x191_on_bus_0_is_a_relay_malfunction_and_blocks_every_later_tx()
    assert not judge_log(car_log(tracks_bus=0), panda_or_skip()).relay_malfunction


def test_the_cameras_own_lta_on_bus_0_is_one_too() -> None:
    v = _judge(camera_lta=True)
    assert v.relay_malfunction and v.relay_malfunction_frame == (0, 0x191) and v.blocked_total > 0


def test_the_same_frames_with_the_tracks_on_bus_1_pass() -> None:
    on_0, on_1 = car_log(tracks_bus=0), car_log(tracks_bus=1)
    assert [(m.arbitration_id, bytes(m.data)) for m in on_0] == [(m.arbitration_id, bytes(m.data)) for m in on_1]
    v = judge_log(on_1, panda_or_skip())
    assert not v.relay_malfunction and v.blocked_total == 0 and v.invalid_rx_total == 0
    assert v.controls_allowed_share == 1.0


# ------------------------------------------------------------ (b) controls allowed
def test_controls_allowed_from_the_pcms_cruise_engaging() -> None:
    panda = panda_or_skip()
    seen = [(v.t, v.controls_allowed) for _, v in verdicts(car_log(), panda)]
    # from PCM_CRUISE's first CRUISE_ACTIVE frame (at 3.0 s) on, not before
    assert not any(c for t, c in seen if t < ENGAGE_S) and all(c for t, c in seen if t > ENGAGE_S)
    v = judge_log(car_log(), panda_or_skip())
    assert v.engaged_at == ENGAGE_S and v.controls_allowed_share == 1.0 == v.controls_allowed_while_cruise_share
    assert v.blocked_total == 0 and v.rx_checks_valid_from == 1.0 and v.rx_checks_invalid_ticks == 0


def test_a_brake_press_ends_controls_until_cruise_engages_again() -> None:
    v = _judge(cruise=((3.0, 4.0), (5.0, math.inf)), brake=((4.0, 4.5),), accel=lambda t: 0.0)
    assert v.blocked_total == 0
    panda = panda_or_skip()
    allowed = {round(v.t, 3): v.controls_allowed for _, v in verdicts(
        car_log(cruise=((3.0, 4.0), (5.0, math.inf)), brake=((4.0, 4.5),)), panda) if v.tx}
    assert allowed[3.03] and not allowed[4.03] and not allowed[4.97] and allowed[5.0]


def test_accel_while_the_driver_presses_gas_is_blocked() -> None:
    scene = {"gas": ((4.0, 5.0),), "accel": lambda t: 0.5 if t >= ENGAGE_S else 0.0}
    v = _judge(**scene)
    # panda's longitudinal_allowed reads the gas of the frame before: every ACC_CONTROL from the first
    # gas PCM_CRUISE (4.0 s) to the first without it (5.0 s, sent before the ECU's frame of that instant)
    n_gas = sum(1 for m in car_log(**scene) if not m.is_rx and 4.0 <= m.timestamp < 5.0)
    assert v.blocked == {0x343: n_gas} and n_gas == 33
    assert v.controls_allowed_while_cruise_share == 1.0      # gas does not end controls on a Toyota


# ------------------------------------------------------- (c) ACC_CONTROL's range
@pytest.mark.parametrize("accel,engaged_ok", [(1.0, True), (-3.0, True), (2.0, True), (-3.5, True),
                                              (2.5, False), (-4.0, False), (0.0, True)])
def test_accel_cmd_range_while_controls_allowed(accel: float, engaged_ok: bool) -> None:
    v = _judge(accel=lambda t: accel)
    acc_times = [m.timestamp for m in car_log(duration=6.0, tracks_bus=None) if not m.is_rx]
    before = sum(1 for t in acc_times if t < ENGAGE_S)
    after = len(acc_times) - before
    # not engaged: only the inactive command (0) goes out; engaged: panda's [-3.5, 2.0] m/s^2
    expected = (0 if accel == 0.0 else before) + (0 if engaged_ok else after)
    assert v.blocked_total == expected, (accel, v.blocked)


# ------------------------------------------------------------ (d) invalid RX
@pytest.mark.parametrize("name,addr", [("PCM_CRUISE", 0x1D2), ("STEER_TORQUE_SENSOR", 0x260)])
def test_bad_checksums_are_invalid_rx_and_end_controls(name: str, addr: int) -> None:
    scene = {"bad_checksum": {name: ((4.0, 4.5),)}, "accel": lambda t: 0.0}
    log = car_log(**scene)
    n_bad = sum(1 for m in log if m.arbitration_id == addr and 4.0 <= m.timestamp < 4.5)
    v = judge_log(log, panda_or_skip())
    assert v.invalid_rx == {addr: n_bad} and n_bad > 0
    assert v.controls_allowed_share is not None and v.controls_allowed_share < 0.5   # off from 4.0 s on
    assert all(4.0 <= t < 4.5 and a == addr for t, _, a, _ in v.first_invalid_rx)


def test_messages_without_a_checksum_are_not_checked() -> None:
    """WHEEL_SPEEDS and BRAKE_MODULE carry no checksum: panda's checks ignore their last byte."""
    v = _judge(bad_checksum={"WHEEL_SPEEDS": ((4.0, 4.5),), "BRAKE_MODULE": ((4.0, 4.5),)})
    assert v.invalid_rx_total == 0 and v.blocked_total == 0


def test_a_silent_rx_check_lags_at_the_next_tick() -> None:
    v = _judge(silent={"BRAKE_MODULE": ((3.5, 5.0),)}, accel=lambda t: 0.0)
    assert v.rx_checks_invalid_ticks == 1                     # the 5.0 s tick: 1.5 s without it
    panda = panda_or_skip()
    ticks: list[tuple[float, bool]] = []
    list(verdicts(car_log(silent={"BRAKE_MODULE": ((3.5, 5.0),)}), panda,
                  on_tick=lambda t: ticks.append((t, panda.controls_allowed))))
    assert dict(ticks)[4.0] and not dict(ticks)[5.0]


# --------------------------------------------------------------- the frames' bus
def test_the_bus_comes_from_the_channel_or_a_map() -> None:
    log = car_log(duration=2.5)
    for m in log:
        m.channel = f"can{m.channel}"
    with pytest.raises(PandaSafetyError, match="bus_of"):
        judge_log(log, panda_or_skip())
    v = judge_log(log, panda_or_skip(), bus_of={"can0": 0, "can1": 1})
    assert v.rx_frames + v.tx_frames == len(log) and not v.relay_malfunction
    with pytest.raises(PandaSafetyError, match="does not name"):
        judge_log(log, panda_or_skip(), bus_of=bus_by_channel({"can0": 0}))


def test_a_log_reads_back_with_its_buses(tmp_path: Path) -> None:
    """ASC, BLF and candump keep the channel and the direction: a written log judges as the frames it
    was written from (candump names channel N canN, which takes a bus map: a SocketCAN name is no bus)."""
    log = car_log(duration=4.0)
    for suffix in ("asc", "blf", "log"):
        path = tmp_path / f"bus.{suffix}"
        with can.Logger(str(path)) as out:
            for m in log:
                out.on_message_received(m)
        back = list(can.LogReader(str(path)))
        assert {m.channel for m in back} == ({"can0", "can1"} if suffix == "log" else {0, 1})
        assert sum(not m.is_rx for m in back) == sum(not m.is_rx for m in log) > 0     # and Tx/Rx
        bus_of = {"can0": 0, "can1": 1} if suffix == "log" else None
        assert judge_log(back, panda_or_skip(), bus_of=bus_of).as_dict() == judge_log(log, panda_or_skip()).as_dict()


def test_frames_no_bus_carries_are_refused() -> None:
    panda = panda_or_skip()
    with pytest.raises(PandaSafetyError, match="9 data bytes"):
        panda.rx(can.Message(arbitration_id=0x1D2, data=bytes(9), is_fd=True, check=False))
    with pytest.raises(PandaSafetyError, match="bus 8"):
        panda.tx(_acc(0.0), bus=8)
    with pytest.raises(PandaSafetyError, match="unknown safety mode"):
        PandaSafety("toyoda")
    with pytest.raises(PandaSafetyError, match="platform"):
        PandaSafety.for_platform("TOYOTA_RAV5")


def test_error_and_remote_frames_reach_no_hook() -> None:
    log = car_log(duration=2.0)
    extra = [can.Message(timestamp=1.0, is_error_frame=True, channel=0),
             can.Message(timestamp=1.0, arbitration_id=0x191, is_remote_frame=True, dlc=8, channel=0)]
    v = judge_log(sorted(log + extra, key=lambda m: m.timestamp), panda_or_skip())
    assert v.skipped == 2 and v.rx_frames + v.tx_frames == len(log)


# ------------------------------------------------------------------- the build
def test_no_compiler_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FS_ECU_PANDA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(PandaSafetyUnavailable, match="no C compiler"):
        build.library_path()
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").iterdir())


def test_no_cffi_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cffi", None)
    with pytest.raises(PandaSafetyUnavailable, match="cffi"):
        build.load()


def test_the_library_is_built_once_into_the_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    try:
        build.library_path()
    except PandaSafetyUnavailable as exc:
        pytest.skip(str(exc))
    monkeypatch.setenv("FS_ECU_PANDA_CACHE", str(tmp_path))
    lib = build.library_path()
    assert lib.parent == tmp_path and lib.name.startswith("libpanda_safety-opendbc-")
    stamp = lib.stat().st_mtime_ns
    assert build.library_path() == lib and lib.stat().st_mtime_ns == stamp
    assert [p.name for p in tmp_path.iterdir()] == [lib.name]          # no temporary left behind
    assert not list(Path(build.__file__).parent.glob("*.so"))           # nothing in the source tree


# --------------------------------------------------- the ECU's frames from the HIL
@pytest.fixture(scope="module")
def hil_log(tmp_path_factory: pytest.TempPathFactory) -> list[can.Message]:
    panda_or_skip()
    return record_hil_log(str(tmp_path_factory.mktemp("hil") / "rav4.asc"))


ECU_IDS = frozenset({0x343, 0x2E4, 0x412, 0x191})


def test_the_hil_log_records_each_frames_bus_and_direction(hil_log: list[can.Message]) -> None:
    where = {(m.channel, m.is_rx, m.arbitration_id in ECU_IDS and not m.is_rx) for m in hil_log}
    tracks = {m.arbitration_id for m in hil_log if m.channel == 1}
    assert where == {(0, True, False), (1, True, False), (0, False, True)}
    assert tracks and min(tracks) >= 0x180 and max(tracks) < 0x1A0            # the radar's bus: its tracks only


def test_the_real_code_passes_the_ecus_frames_on_the_two_bus_layout(hil_log: list[can.Message]) -> None:
    v = judge_log(hil_log, panda_or_skip())        # each frame's bus and direction as the log recorded them
    assert v.tx_frames > 3000 and not v.relay_malfunction
    assert v.blocked_total == 0 and v.invalid_rx_total == 0, (v.first_blocked, v.first_invalid_rx)
    assert v.rx_checks_valid_from == 1.0 and v.rx_checks_invalid_ticks == 0
    assert v.engaged_at == pytest.approx(3.0, abs=0.05)
    # the brake at 25 s ends controls until the driver engages again; while cruise is on they hold
    assert v.controls_allowed_while_cruise_share is not None and v.controls_allowed_while_cruise_share >= 0.99
    assert v.controls_allowed_share is not None and 0.8 < v.controls_allowed_share < 0.99


def test_the_one_bus_layout_is_a_relay_malfunction(hil_log: list[can.Message]) -> None:
    v = judge_log(hil_log, panda_or_skip(), bus_of=lambda _m: 0)     # the same frames, every one on bus 0
    assert v.relay_malfunction and v.relay_malfunction_frame == (0, 0x191) and v.relay_malfunction_at == 2.0
    later = sum(1 for m in hil_log if not m.is_rx and m.timestamp >= 2.0)
    assert v.blocked_total == later > 3000


def test_the_hils_car_side_on_one_bus_is_flagged() -> None:
    """The car side with no radar bus puts the tracks on bus 0: panda's relay check flags it at once."""
    from hil.vehicles.toyota_rav4_tss2.carside import ToyotaVehicleSide

    judge = LogJudge(panda_or_skip())
    with can.Bus(interface="virtual", channel="one-bus-car", receive_own_messages=False) as bus:
        side = ToyotaVehicleSide(bus, log=judge)
        assert side.radar_bus_no == 0
        for k in range(60):
            t = k * 0.05
            side.send_tracks([(30.0, 0.0, 0.0), (40.0, 3.5, 0.0)], t)
    v = judge.finish(3.0)
    assert v.relay_malfunction and v.relay_malfunction_frame == (0, 0x191)


# ------------------------------------------------------------------ the command
def test_the_command_judges_a_log_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from hil.panda_safety.__main__ import main

    panda_or_skip()
    for name, scene, rc in (("two.asc", {}, 0), ("one.asc", {"tracks_bus": 0}, 1)):
        with can.Logger(str(tmp_path / name)) as out:
            for m in car_log(duration=4.0, **scene):
                out.on_message_received(m)
        assert main([str(tmp_path / name), "--platform", "TOYOTA_RAV4_TSS2", "--tx-ids", "0x343"]) == rc
        verdict = json.loads(capsys.readouterr().out)
        assert verdict["relay_malfunction"] == (rc == 1) and verdict["tx_frames"] == round(4 * ACC_HZ) + 1
    assert verdict["relay_malfunction_frame"] == [0, "0x191"] and verdict["blocked"] == {"0x343": 67}
    assert main([str(tmp_path / "missing.asc"), "--platform", "TOYOTA_RAV4_TSS2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing.asc" in err
    assert main([str(tmp_path / "two.asc"), "--platform", "TOYOTA_RAV5"]) == 2
    assert "TOYOTA_RAV5" in capsys.readouterr().err


def test_the_clock_follows_the_log_and_refuses_what_no_clock_does() -> None:
    panda = panda_or_skip()
    ticks: list[float] = []
    panda.advance(100.25, ticks.append)
    panda.advance(103.5, ticks.append)
    panda.advance(102.0, ticks.append)                     # another process's clock: panda's stays at 103.5
    assert ticks == [101.25, 102.25, 103.25] and panda.ticks == 3 == panda.mode_age_ticks
    with pytest.raises(PandaSafetyError, match="not one log's clock"):
        panda.advance(1.7e9)
    with pytest.raises(PandaSafetyError, match="timestamp"):
        panda.advance(math.nan)


def test_the_judge_listens_on_real_buses_with_the_runs_clock() -> None:
    """As the HIL would wire it: python-can virtual buses named per panda bus, the simulated clock."""
    log = car_log(duration=4.0, silent={"PCM_CRUISE": ((3.5, 4.5),)})
    buses = {name: (can.Bus(interface="virtual", channel=f"panda-test-{name}"),
                    can.Bus(interface="virtual", channel=f"panda-test-{name}")) for name in ("pt", "radar")}
    now = [0.0]
    judge = LogJudge(panda_or_skip(), bus_of={"panda-test-pt": 0, "panda-test-radar": 1},
                     is_tx=tx_ids({0x343}), clock=lambda: now[0])
    try:
        for m in log:
            now[0] = m.timestamp
            tx, rx = buses["radar" if m.channel == 1 else "pt"]
            tx.send(m)
            judge.on_message_received(rx.recv(timeout=1.0))
        assert judge.finish(4.0) is judge.verdict
        v = judge.verdict
        assert v.rx_frames + v.tx_frames == len(log) and v.blocked_total == 0 and not v.relay_malfunction
        assert v.ticks == 4 and v.rx_checks_invalid_ticks == 0
        judge.finish(5.0)          # PCM_CRUISE silent since 3.5 s: the 5 s tick finds it lagging
        assert v.ticks == 5 and v.rx_checks_invalid_ticks == 1 and not judge.safety.controls_allowed
    finally:
        for pair in buses.values():
            for bus in pair:
                bus.shutdown()
