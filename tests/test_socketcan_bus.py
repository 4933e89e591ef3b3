"""SocketCAN behaviour the ECU and the HIL rely on, on a real vcan0 (plain python-can).

These are the places where python-can's in-process `virtual` bus differs from the kernel:
echo/loopback semantics, kernel-side receive filters, error frames, the BCM periodic
sender and kernel receive timestamps. Run with `python -m hil.vcan -- python -m pytest -m socketcan`.
"""

from __future__ import annotations

import socket
import struct
import time

import can
import pytest
from can.interfaces.socketcan import CyclicSendTask

from fs_ecu.can.codec import FsCodec, Reject

from socketcan_helpers import CHANNEL, QUIET, RECV_TIMEOUT, collect, drain, vcan_bus  # noqa: F401

pytestmark = pytest.mark.socketcan

SOL_CAN_RAW = 101           # linux/can/raw.h
CAN_RAW_FILTER = 1
CAN_EFF_FLAG = 0x80000000
CAN_ERR_BUSOFF, CAN_ERR_BUSERROR = 0x40, 0x80   # linux/can/error.h error classes


def frame(can_id: int, data: bytes = b"\x00" * 8, **kw: object) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=kw.pop("is_extended_id", False), **kw)


def test_other_sockets_see_a_frame_the_sender_does_not(vcan_bus):
    tx, rx = vcan_bus(), vcan_bus()
    tx.send(frame(0x123, b"\x01\x02\x03"))
    got = rx.recv(RECV_TIMEOUT)
    assert got is not None, "a second socket on vcan0 must see the frame"
    assert (got.arbitration_id, bytes(got.data), got.channel) == (0x123, b"\x01\x02\x03", CHANNEL)
    assert tx.recv(QUIET) is None, "the sending socket must not get its own frame by default"


def test_receive_own_messages_echoes_once_to_the_sender(vcan_bus):
    tx, rx = vcan_bus(receive_own_messages=True), vcan_bus()
    tx.send(frame(0x124, b"\xAA"))
    own = tx.recv(RECV_TIMEOUT)
    assert own is not None and own.arbitration_id == 0x124
    assert rx.recv(RECV_TIMEOUT).arbitration_id == 0x124
    assert drain(tx) == [] and drain(rx) == [], "exactly one copy per socket"


def test_without_local_loopback_no_other_local_socket_sees_the_frame(vcan_bus):
    # vcan has no wire: with loopback off the frame reaches nobody on this host (a local HIL
    # would see nothing from such an ECU). python-can's virtual bus has no such switch.
    tx, rx = vcan_bus(local_loopback=False), vcan_bus()
    tx.send(frame(0x125))
    assert rx.recv(QUIET) is None


def _kernel_filters(bus: can.BusABC) -> list[tuple[int, int]]:
    raw = bus.socket.getsockopt(SOL_CAN_RAW, CAN_RAW_FILTER, 8 * 16)
    return [struct.unpack_from("=II", raw, i) for i in range(0, len(raw), 8)]


def test_can_filters_are_installed_in_the_kernel_and_drop_frames_there(vcan_bus):
    codec = FsCodec()
    filters = [{"can_id": fid, "can_mask": 0x7FF, "extended": False} for fid in codec.rx_specs]
    rx = vcan_bus(can_filters=filters)
    tx = vcan_bus()
    # read back from the kernel: standard-ID only (EFF flag in the mask, not in the ID)
    assert sorted(_kernel_filters(rx)) == sorted((fid, 0x7FF | CAN_EFF_FLAG) for fid in codec.rx_specs)
    for can_id, ext in ((0x0C0, False), (0x0C1, False), (0x0C0, True), (0x1A0, False), (0x0D0, False)):
        tx.send(frame(can_id, is_extended_id=ext))
    # read the raw socket, below python-can: what is there is what the kernel let through
    rx.socket.settimeout(RECV_TIMEOUT)
    got = []
    for _ in range(2):
        can_id, = struct.unpack_from("=I", rx.socket.recv(16))
        got.append(can_id)
    rx.socket.settimeout(QUIET)
    with pytest.raises(socket.timeout):
        rx.socket.recv(16)
    assert got == [0x0C0, 0x0D0]


def test_error_frames_bypass_id_filters_and_are_rejected_by_frame_type(vcan_bus):
    # Error frames are matched against the error mask, not the ID filters: a socket filtering
    # for EGO_SPEED (0x0C0) still receives an error frame whose class bits read 0x0C0.
    ego = FsCodec().rx_specs[0x0C0]
    rx = vcan_bus(can_filters=[{"can_id": ego.frame_id, "can_mask": 0x7FF, "extended": False}])
    rx_no_err = vcan_bus(ignore_rx_error_frames=True)
    tx = vcan_bus()
    tx.send(can.Message(arbitration_id=CAN_ERR_BUSOFF | CAN_ERR_BUSERROR, is_error_frame=True,
                        is_extended_id=False, data=bytes(8)))
    err = rx.recv(RECV_TIMEOUT)
    assert err is not None and err.is_error_frame and err.arbitration_id == ego.frame_id
    assert rx_no_err.recv(QUIET) is None, "ignore_rx_error_frames=True must keep error frames out"
    codec = FsCodec()
    assert codec.receive(err) is None
    assert codec.stats.rejected[Reject.FRAME_TYPE] == 1 and not codec.stats.accepted


def test_bcm_periodic_sender_runs_in_the_kernel(vcan_bus):
    tx, rx = vcan_bus(), vcan_bus()
    period = 0.02
    task = tx.send_periodic(frame(0x0C0, b"\x01" * 8), period)
    try:
        assert isinstance(task, CyclicSendTask), "socketcan must use the kernel BCM, not a Python thread"
        frames = collect(rx, 1.0)
        task.modify_data(frame(0x0C0, b"\x02" * 8))
        later = collect(rx, 0.3)
    finally:
        task.stop()
    drain(rx)
    assert rx.recv(QUIET) is None, "no frame after stop()"
    assert all(bytes(m.data) == b"\x01" * 8 for m in frames)
    assert later and bytes(later[-1].data) == b"\x02" * 8, "modify_data must change the frames in flight"
    # Kernel timers keep the period even where Python is slow (the VM): loose bounds.
    assert 25 <= len(frames) <= 75, f"{len(frames)} frames in 1 s at {period * 1e3:.0f} ms"
    gaps = sorted(b.timestamp - a.timestamp for a, b in zip(frames, frames[1:]))
    median = gaps[len(gaps) // 2]
    assert 0.5 * period <= median <= 1.5 * period, f"median period {median * 1e3:.1f} ms"


def test_kernel_timestamps_mark_arrival_not_the_read(vcan_bus):
    tx, rx1, rx2 = vcan_bus(), vcan_bus(), vcan_bus()
    t_send = time.time()
    tx.send(frame(0x126))
    time.sleep(0.5)
    t_read = time.time()
    a, b = rx1.recv(RECV_TIMEOUT), rx2.recv(RECV_TIMEOUT)
    assert a is not None and b is not None
    assert t_send - 0.01 <= a.timestamp <= t_read - 0.4, (t_send, a.timestamp, t_read)
    assert abs(a.timestamp - b.timestamp) < 1e-3, "both sockets get the stamp of the same arrival"
