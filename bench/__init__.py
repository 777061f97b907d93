"""Benchmarks, run as scripts (``python bench/NAME.py``).

A package only so that mypy tells ``bench/emulator.py`` from the ``emulator`` package.
"""
