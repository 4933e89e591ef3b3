"""Fast decoding of recorded CAN logs into (t, gap, rel_speed, ego_speed) time series.

See docs/log_decoding.md. Entry points: :func:`decode_log` (one log),
:func:`decode_many` (fleets: local processes or a Dask cluster),
:func:`load_series` (read a decoded series or a drive CSV back).
"""

from fs_ecu.logs.decode.decode import DecodeResult, decode_log, output_name
from fs_ecu.logs.decode.fleet import decode_many
from fs_ecu.logs.decode.frames import FrameChunk, LogFormatError
from fs_ecu.logs.decode.layout import LayoutError, MessageLayout, SignalLayout
from fs_ecu.logs.decode.lead import LeadSelector, LeadSelectorParams
from fs_ecu.logs.decode.profiles import PROFILES, FsEcuProfile, OpendbcProfile, get_profile
from fs_ecu.logs.decode.readers import FrameReader, iter_chunks
from fs_ecu.logs.decode.writers import SeriesFormatError, load_series

__all__ = [
    "DecodeResult", "decode_log", "decode_many", "output_name", "FrameChunk", "LogFormatError",
    "LayoutError", "MessageLayout", "SignalLayout", "LeadSelector", "LeadSelectorParams", "PROFILES",
    "FsEcuProfile", "OpendbcProfile", "get_profile", "FrameReader", "iter_chunks",
    "SeriesFormatError", "load_series",
]
