"""Acceleration structures for ray queries against spheres (filled in below)."""
