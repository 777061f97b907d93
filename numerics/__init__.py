"""Numeric helpers shared by the emulator's and the planner's compiled kernels (``emulator.kernels``,
``controller.planner.kernel``); it imports neither package, nor ``arcos``."""
