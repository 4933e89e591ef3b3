"""A chunk of CAN frames as columns (the unit every stage of the decoder works on)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fs_ecu.logs.formats import LogFormatError

__all__ = ["FrameChunk", "LogFormatError"]


@dataclass
class FrameChunk:
    """Frames in log order. `data` is zero-padded to 8 bytes; `dlc` is the real length.

    `channel` holds small integer codes into the reader's ``channel_names``.
    """

    t: np.ndarray          # float64 seconds
    frame_id: np.ndarray   # uint32 (without flag bits)
    dlc: np.ndarray        # int16 data length in bytes
    data: np.ndarray       # (N, 8) uint8
    is_extended: np.ndarray
    is_remote: np.ndarray
    is_error: np.ndarray
    is_fd: np.ndarray
    channel: np.ndarray    # int16 codes

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def select(self, idx: np.ndarray) -> "FrameChunk":
        return FrameChunk(self.t[idx], self.frame_id[idx], self.dlc[idx], self.data[idx],
                          self.is_extended[idx], self.is_remote[idx], self.is_error[idx],
                          self.is_fd[idx], self.channel[idx])

    @classmethod
    def empty(cls) -> "FrameChunk":
        z = np.zeros(0, bool)
        return cls(np.zeros(0), np.zeros(0, np.uint32), np.zeros(0, np.int16), np.zeros((0, 8), np.uint8),
                   z, z, z, z, np.zeros(0, np.int16))
