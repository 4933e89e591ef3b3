"""HIL replay: recorded drives in closed loop against the unchanged fs_ecu ECU over CAN (see docs/hil.md)."""
