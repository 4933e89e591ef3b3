"""The Toyota RAV4 TSS2 behind a comma.ai panda in Toyota safety mode (the study's car).

Layouts from opendbc (``values.py`` names them); receive in ``carstate.py``, ACC_CONTROL's
content in ``carcontroller.py``, the Toyota checksum and transmit channel beside them, the
registration in ``interface.py``. docs/toyota_rav4.md.
"""
