"""dcf2's command lines (``python -m controller``, ``dcf2-controller``): argument parsing and one module per
command; the work itself is done by ``controller.experiments``, ``controller.control`` and ``controller.viz``."""

from controller.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
