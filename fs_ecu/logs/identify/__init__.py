"""Actuator identification: fit the vehicle model's actuator lag and dead time to recorded maneuvers
(``fit``), with an interval honest enough to certify against."""
