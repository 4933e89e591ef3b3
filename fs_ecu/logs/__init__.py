"""Offline log tools: decoding recorded CAN logs (fs_ecu.logs.decode) and the safe-set overlay."""
