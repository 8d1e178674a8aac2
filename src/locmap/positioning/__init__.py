"""Absolute positioning: trilateration, triangulation, multilateration with clock bias, beacon pose, DOP."""
