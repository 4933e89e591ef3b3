"""Figures of a table: the boundary and slices of the HJ safe set (``figure``) and, for a
certified table, slices of W (``certificate``)."""
