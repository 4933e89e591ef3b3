"""Helpers for the log-decoding tests: synthetic fs_ecu drives written with the real codec."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import can

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.crc import frame_crc


@dataclass
class Drive:
    messages: list[can.Message]
    injected: dict[str, int] = field(default_factory=dict)


def ego_speed(t: float) -> float:
    return 15.0 + 2.0 * math.sin(0.3 * t)


def lead_gap(t: float) -> float:
    return 30.0 + 5.0 * math.sin(0.2 * t)


def lead_rel(t: float) -> float:
    return 1.0 * math.cos(0.2 * t)       # d(gap)/dt


def fs_drive(duration: float = 20.0, t0: float = 1000.0, corrupt: bool = True,
             no_lead: tuple[float, float] = (8.0, 9.0)) -> Drive:
    """EGO_SPEED at 50 Hz and RADAR_LEAD at 20 Hz, encoded with FsCodec; optionally with
    injected bad frames that each must cost exactly one rejection of a known reason."""
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
    events: list[tuple[float, str]] = []
    n_ego, n_radar = int(duration * 50), int(duration * 20)
    events += [(t0 + i * 0.02, "EGO_SPEED") for i in range(n_ego)]
    events += [(t0 + i * 0.05 + 0.003, "RADAR_LEAD") for i in range(n_radar)]
    events.sort()
    msgs: list[can.Message] = []
    injected = {"checksum": 0, "counter": 0, "dlc": 0, "range": 0, "frame_type": 0}
    k = 0
    for ts, name in events:
        t = ts - t0
        if name == "EGO_SPEED":
            sig = {"SPEED": round(ego_speed(t), 2)}
        else:
            valid = not (no_lead[0] <= t < no_lead[1])
            sig = {"LEAD_GAP": round(lead_gap(t), 2) if valid else 0.0,
                   "LEAD_REL_SPEED": round(lead_rel(t), 2) if valid else 0.0, "LEAD_VALID": int(valid)}
        msg = codec.encode(name, sig, timestamp=ts)
        msg.channel = "vcan0"
        k += 1
        if corrupt and k % 97 == 0 and name == "EGO_SPEED":
            # a RANGE frame in sequence: SPEED raw 0xFFFF (655.35 m/s > 70), counter kept, CRC recomputed
            data = bytearray(msg.data)
            data[0] = data[1] = 0xFF
            data[7] = frame_crc(msg.arbitration_id, data[:7])
            msgs.append(can.Message(timestamp=ts, arbitration_id=msg.arbitration_id, data=data,
                                    is_extended_id=False, channel="vcan0"))
            injected["range"] += 1
            continue
        msgs.append(msg)
        if not corrupt:
            continue
        if k % 101 == 0:      # duplicate (same counter) -> COUNTER
            msgs.append(can.Message(timestamp=ts + 0.0005, arbitration_id=msg.arbitration_id, data=msg.data,
                                    is_extended_id=False, channel="vcan0"))
            injected["counter"] += 1
        elif k % 103 == 0:    # bit flip in a copy -> CHECKSUM (the stream's counter state is untouched)
            data = bytearray(msg.data)
            data[2] ^= 0x10
            msgs.append(can.Message(timestamp=ts + 0.0005, arbitration_id=msg.arbitration_id, data=data,
                                    is_extended_id=False, channel="vcan0"))
            injected["checksum"] += 1
        elif k % 107 == 0:    # truncated copy -> DLC
            msgs.append(can.Message(timestamp=ts + 0.0005, arbitration_id=msg.arbitration_id, data=msg.data[:7],
                                    is_extended_id=False, channel="vcan0"))
            injected["dlc"] += 1
        elif k % 109 == 0:    # the same ID as a 29-bit frame -> FRAME_TYPE
            msgs.append(can.Message(timestamp=ts + 0.0005, arbitration_id=msg.arbitration_id, data=msg.data,
                                    is_extended_id=True, channel="vcan0"))
            injected["frame_type"] += 1
    # unrelated traffic: must be ignored (counted as other IDs)
    for i in range(0, n_ego, 5):
        msgs.append(can.Message(timestamp=t0 + i * 0.02 + 0.001, arbitration_id=0x3FF, data=bytes(8),
                                is_extended_id=False, channel="vcan0"))
    msgs.sort(key=lambda m: m.timestamp)
    return Drive(msgs, injected)


def write_log(messages: list[can.Message], path: Path) -> Path:
    """Write with python-can's own writer for the suffix (can.Logger)."""
    with can.Logger(str(path)) as logger:
        for m in messages:
            logger.on_message_received(m)
    return path
