"""The alive-counter rule (AUTOSAR E2E): a jump of up to max_delta_counter is "OK, data lost".

Unit level (MessageState, the codec) and on the bus: one lost radar frame no longer costs the
re-engage time, two in a row still do (the default tolerates one), and the strict rule
(max_delta_counter = 1) is still available.
"""

from __future__ import annotations

import pytest

from fs_ecu.can.codec import FrameRejected, FsCodec, Reject
from fs_ecu.can.rx_state import CounterStatus, MessageState
from fs_ecu.model.config import ConfigError, config_from_mapping, load_config
from fs_ecu.ecu.states import Fault

from ecu_helpers import DT, Harness, config_with

import yaml


@pytest.mark.parametrize("max_delta", [1, 2, 3, 14])
def test_every_delta_for_each_max_delta_counter(max_delta: int) -> None:
    for last in (0, 7, 15):
        for delta in range(16):
            st = MessageState("X", 0x100, max_delta_counter=max_delta)
            assert st.check_counter(last) is CounterStatus.INITIAL
            got = st.check_counter((last + delta) % 16)
            want = (CounterStatus.REPEATED if delta == 0 else CounterStatus.OK if delta == 1
                    else CounterStatus.OK_SOME_LOST if delta <= max_delta else CounterStatus.WRONG_SEQUENCE)
            assert got is want, (last, delta)
            assert st.lost == (delta - 1 if got is CounterStatus.OK_SOME_LOST else 0)
            assert st.counter == (last + delta) % 16      # every checked frame re-syncs


def test_a_stale_input_forgets_its_counter() -> None:
    st = MessageState("X", 0x100, timeout_s=0.15)
    st.check_counter(3, now=0.0)
    st.accept(0.0)
    assert st.check_counter(3, now=0.1) is CounterStatus.REPEATED   # fresh: a repeat is an error
    st.accept(0.1)
    assert st.check_counter(9, now=0.25) is CounterStatus.WRONG_SEQUENCE  # 0.15 after: still fresh
    assert st.check_counter(2, now=0.26 + 0.15) is CounterStatus.INITIAL  # stale: re-syncs
    with pytest.raises(ValueError):
        MessageState("X", 1, max_delta_counter=0)
    with pytest.raises(ValueError):
        MessageState("X", 1, max_delta_counter=15)   # a jump of 15 is one step back: never "lost"


def _ego(counter: int) -> bytearray:
    return FsCodec(tx=("EGO_SPEED",)).encode_data("EGO_SPEED", {"SPEED": 5.0}, counter)


def test_codec_counts_lost_frames_and_rejects_repeats_and_large_jumps() -> None:
    rx = FsCodec()
    rx.check(0x0C0, _ego(0))
    rx.check(0x0C0, _ego(2))                       # one lost: OK, data lost
    assert rx.stats.data_lost == {"EGO_SPEED": 1}
    with pytest.raises(FrameRejected) as exc:
        rx.check(0x0C0, _ego(2))                   # a repeat
    assert exc.value.reason is Reject.COUNTER and "repeated" in str(exc.value)
    with pytest.raises(FrameRejected, match="wrong_sequence"):
        rx.check(0x0C0, _ego(5))                   # two lost: beyond the default
    rx.check(0x0C0, _ego(6))                       # re-synced on the jumped frame
    assert rx.stats.data_lost == {"EGO_SPEED": 1}
    strict = FsCodec(max_delta_counter=1)
    strict.check(0x0C0, _ego(0))
    with pytest.raises(FrameRejected, match="counter"):
        strict.check(0x0C0, _ego(2))
    assert rx.stats.as_dict()["data_lost"] == {"EGO_SPEED": 1}


@pytest.mark.parametrize("value", [0, 15, 1.5, "2", True])
def test_config_key_is_validated(value) -> None:
    data = yaml.safe_load(open(load_config("paper").source, encoding="utf-8"))
    data.setdefault("ecu", {})["max_delta_counter"] = value
    with pytest.raises(ConfigError) as exc:
        config_from_mapping(data, "test.yaml")
    assert exc.value.key == "ecu.max_delta_counter"


def _drive_with_drops(h: Harness, t_end: float, drop_radar_ticks: set[int]) -> None:
    """Steady inputs; the radar frames of the given ticks are encoded (counter advances) but lost."""
    for k in range(h.k, int(round(t_end / DT)) + 1):
        h.t = k * DT
        if k % 2 == 0:
            h.send_ego(10.0)
        if k % 5 == 0:
            msg = h.car.encode("RADAR_LEAD", {"LEAD_GAP": 30.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1}, h.t)
            if k not in drop_radar_ticks:
                h.send_raw(msg)
        h.service(k * DT)
    h.k = int(round(t_end / DT)) + 1


def test_one_lost_radar_frame_keeps_the_ecu_engaged() -> None:
    with Harness(config_with()) as h:
        _drive_with_drops(h, 1.0, set())
        assert h.last_cmd()["ENGAGED"] == 1
        n = len(h.commands)
        _drive_with_drops(h, 2.0, {120})           # the 1.20 s radar frame is lost
        assert all(s["ENGAGED"] == 1 for _, s in h.commands[n:])
        assert h.node.codec.stats.data_lost == {"RADAR_LEAD": 1}
        assert h.node.codec.stats.rejected_total == 0
        assert not any(s["FAULT"] & (Fault.RADAR_INVALID | Fault.FRAME_REJECTED) for _, s in h.statuses)


@pytest.mark.parametrize("max_delta, drops, engaged", [
    (2, {120, 125}, False),    # two lost in a row: the next jump (3) is an error
    (3, {120, 125}, True),     # unless the config tolerates it
    (1, {120}, False),         # the strict rule of before
])
def test_lost_frames_beyond_max_delta_counter_disengage(max_delta: int, drops: set[int], engaged: bool) -> None:
    cfg = config_with(max_delta_counter=max_delta)
    with Harness(cfg) as h:
        _drive_with_drops(h, 1.0, set())
        n = len(h.commands)
        _drive_with_drops(h, 2.0, drops)
        assert all(s["ENGAGED"] == 1 for _, s in h.commands[n:]) is engaged
        rejected = h.node.codec.stats.rejected[Reject.COUNTER]
        assert rejected == (0 if engaged else 1)
        if not engaged:   # the jumped frame re-synced: engaged again reengage_cycles later
            assert h.last_cmd()["ENGAGED"] == 1
