"""Our own DBC (``dbc/fs_ecu.dbc``): EGO_SPEED + RADAR_LEAD in, CRUISE_CMD + ECU_STATUS out."""
