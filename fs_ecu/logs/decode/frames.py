"""A chunk of CAN frames as columns (the unit every stage of the decoder works on)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fs_ecu.logs.formats import LogFormatError

__all__ = ["FrameChunk", "LogFormatError"]


_COLUMNS = ("t", "frame_id", "dlc", "data", "is_extended", "is_remote", "is_error", "is_fd", "channel")


@dataclass
class FrameChunk:
    """Frames in log order. `data` is zero-padded to 8 bytes; `dlc` is the real length.

    `channel` holds small integer codes into the reader's ``channel_names``. A reader that keeps
    only some IDs (``FrameReader(keep_ids=...)``) sets `n_read` (lines read, kept or not) and
    `t_range` (their first and last time), so counts and the time grid do not depend on the filter.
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
    t_range: tuple[float, float] | None = None
    n_read: int | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def frames_read(self) -> int:
        return len(self) if self.n_read is None else self.n_read

    def time_range(self) -> tuple[float, float] | None:
        """(first, last) time of every frame read for this chunk; None for an empty chunk."""
        if self.t_range is not None:
            return self.t_range
        return (float(self.t.min()), float(self.t.max())) if len(self) else None

    def keep_ids(self, ids: np.ndarray) -> "FrameChunk":
        """Only the frames with these IDs; `n_read` and `t_range` still describe the whole chunk."""
        sub = self.select(np.flatnonzero(np.isin(self.frame_id, ids)))
        return replace(sub, t_range=self.time_range(), n_read=self.frames_read)

    def select(self, idx: np.ndarray) -> "FrameChunk":
        return FrameChunk(self.t[idx], self.frame_id[idx], self.dlc[idx], self.data[idx],
                          self.is_extended[idx], self.is_remote[idx], self.is_error[idx],
                          self.is_fd[idx], self.channel[idx])

    @classmethod
    def concat(cls, chunks: "list[FrameChunk]") -> "FrameChunk":
        """One chunk of several (in order); `n_read` and `t_range` cover them all."""
        if len(chunks) == 1:
            return chunks[0]
        t, fid, dlc, data, ext, rem, err, fd, ch = (np.concatenate([getattr(c, f) for c in chunks]) for f in _COLUMNS)
        spans = [r for r in (c.time_range() for c in chunks) if r is not None]
        span = (min(a for a, _ in spans), max(b for _, b in spans)) if spans else None
        return cls(t, fid, dlc, data, ext, rem, err, fd, ch, t_range=span, n_read=sum(c.frames_read for c in chunks))

    @classmethod
    def empty(cls) -> "FrameChunk":
        z = np.zeros(0, bool)
        return cls(np.zeros(0), np.zeros(0, np.uint32), np.zeros(0, np.int16), np.zeros((0, 8), np.uint8),
                   z, z, z, z, np.zeros(0, np.int16))
