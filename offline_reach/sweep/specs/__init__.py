"""The shipped sweep specs (fs-reach sweep NAME)."""
