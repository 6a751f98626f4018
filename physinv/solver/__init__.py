"""The solve, in the order it runs: blocks → linearize (identification) → transcription →
prepare → phase1 → phase2 (and classical) → pipeline (``solve``: merged ``Result``).

Importing this package loads nothing heavy; each module imports its own solver (cvxpy, CasADi).
"""
