"""The reach configs of the shipped tables (fs-reach build NAME)."""
