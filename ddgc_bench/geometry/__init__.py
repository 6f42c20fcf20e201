"""Geometry helpers: SE(3) poses (se3), and further geometric queries."""
