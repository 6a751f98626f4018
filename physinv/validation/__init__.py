"""Validation of physinv's estimates against measurements (in-vivo knee loads: `knee_loads`)."""
