"""Fast decoding of recorded CAN logs into (t, gap, rel_speed, ego_speed) time series.

See docs/log_decoding.md. Entry points: :func:`decode_log` (one log),
:func:`decode_many` (fleets: local processes or a Dask cluster),
:func:`load_series` (read a decoded series or a drive CSV back).
"""

from .decode import DecodeResult, decode_log, output_name
from .fleet import decode_many
from .frames import FrameChunk, LogFormatError
from .layout import LayoutError, MessageLayout, SignalLayout
from .lead import LeadSelector, LeadSelectorParams
from .profiles import PROFILES, FsEcuProfile, ToyotaRav4Profile, get_profile
from .readers import FrameReader, iter_chunks
from .writers import SeriesFormatError, load_series

__all__ = [
    "DecodeResult", "decode_log", "decode_many", "output_name", "FrameChunk", "LogFormatError",
    "LayoutError", "MessageLayout", "SignalLayout", "LeadSelector", "LeadSelectorParams", "PROFILES",
    "FsEcuProfile", "ToyotaRav4Profile", "get_profile", "FrameReader", "iter_chunks",
    "SeriesFormatError", "load_series",
]
