"""Lead selection among the Toyota radar's track slots: re-exported from :mod:`fs_ecu.model.lead_selection`.

The selector lives in the model layer since the RAV4 vehicle interface (``fs_ecu.ecu``, which
must not import the log tools) picks its lead with the very same rule as the decoder.
"""

from fs_ecu.model.lead_selection import NO_TARGET_M, LeadSelector, LeadSelectorParams

__all__ = ["LeadSelectorParams", "LeadSelector", "NO_TARGET_M"]
