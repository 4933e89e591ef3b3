"""Real driving data against tables: the share of recorded states inside each safe set
(``fractions``). The only room of offline_reach that reads drive logs (fs_ecu.logs)."""
