"""Which decoding profile a CAN log belongs to, from the message IDs of its first frames.

Why: a default profile silently applied to a log of another bus decodes to NaN; the IDs
present say which DBC the log was recorded with.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fs_ecu.logs.decode.frames import FrameChunk, LogFormatError
from fs_ecu.logs.decode.profiles import PROFILES
from fs_ecu.logs.decode.readers import FrameReader

__all__ = ["detect_profile", "check_profile", "profile_ids"]


def profile_ids() -> dict[str, np.ndarray]:
    """Message IDs each profile decodes."""
    return {name: make().ids for name, make in PROFILES.items()}


def _hex_ids(ids: np.ndarray, most: int = 6) -> str:
    text = " ".join(f"0x{int(i):03X}" for i in ids[:most])
    return text + (f" ... ({ids.size} IDs)" if ids.size > most else "")


def _first_chunk(path: str | Path, max_frames: int) -> FrameChunk:
    reader = FrameReader(path, block_bytes=1 << 20, chunk_frames=max_frames)
    chunk = next(iter(reader), None)
    if chunk is None or len(chunk) == 0:
        raise LogFormatError(str(path), "no CAN frames in this log")
    return chunk


def check_profile(path: str | Path, profile: str, max_frames: int = 50_000) -> None:
    """Refuse (before decoding) a log whose first frames hold none of `profile`'s IDs."""
    chunk = _first_chunk(path, max_frames)
    pid = profile_ids()[profile]
    if not np.isin(chunk.frame_id, pid).any():
        raise LogFormatError(str(path), f"none of its first {len(chunk)} frames has an ID of the {profile} profile "
                                        f"({_hex_ids(pid)}); IDs found: {_hex_ids(np.unique(chunk.frame_id))}: "
                                        f"wrong --profile? (--profile auto detects it)")


def detect_profile(path: str | Path, max_frames: int = 50_000) -> str:
    """The profile with the most frames among the first `max_frames`; LogFormatError if none matches."""
    chunk = _first_chunk(path, max_frames)
    ids = profile_ids()
    hits = {name: int(np.isin(chunk.frame_id, pid).sum()) for name, pid in ids.items()}
    best = max(hits, key=lambda n: hits[n])
    if hits[best] == 0:
        known = "; ".join(f"{name}: {_hex_ids(pid)}" for name, pid in ids.items())
        found = _hex_ids(np.unique(chunk.frame_id))
        raise LogFormatError(str(path), f"not a log of a known bus: none of its first {len(chunk)} frames has an "
                                        f"ID of a decoding profile ({known}); IDs found: {found}")
    return best
