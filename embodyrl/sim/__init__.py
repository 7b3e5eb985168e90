"""Simulator backends behind one small interface (:class:`SimBackend`)."""

from embodyrl.sim.backend import SimBackend
from embodyrl.sim.mujoco_cpu import MujocoCpuBackend

__all__ = ["MujocoCpuBackend", "SimBackend"]
