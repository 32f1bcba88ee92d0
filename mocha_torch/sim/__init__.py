"""Simulation: the batched MuJoCo Warp model with a design per world."""

MAX_COUNT = 2**31 - 1
"""The most worlds, contacts or constraint rows a simulation holds (MuJoCo Warp counts them in 32
bits); configs and command-line options bound every size and seed by it."""
