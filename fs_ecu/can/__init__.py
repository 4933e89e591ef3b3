"""CAN frames: DBC loading, the fs_ecu codec (CRC-8 + alive counter), receive states, transmit channels."""

from fs_ecu.can.codec import CodecStats, EncodeError, FrameRejected, FsCodec, Reject
from fs_ecu.can.crc import crc8_sae_j1850, frame_crc
from fs_ecu.can.dbc import dbc_path, load_dbc
from fs_ecu.can.packer import FramePacker
from fs_ecu.can.unpacker import FrameUnpacker
from fs_ecu.can.rx_state import CounterStatus, MessageState
from fs_ecu.can.tx_channel import TxChannel

__all__ = ["CodecStats", "EncodeError", "FrameRejected", "FsCodec", "Reject", "crc8_sae_j1850", "frame_crc",
           "dbc_path", "load_dbc", "FramePacker", "FrameUnpacker", "CounterStatus", "MessageState", "TxChannel"]
