"""Argument types of the command lines: each checks one value and raises ``argparse.ArgumentTypeError`` with a
one-line reason, so that argparse prints ``usage`` and ``error: argument --x: ...`` and exits 2 before anything
connects or starts."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = [
    "DefaultsFormatter",
    "at_least",
    "finite_float",
    "goal_point",
    "positive_float",
    "positive_int",
    "seed",
    "tcp_port",
]


class DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's help, with each option's default shown unless there is nothing to show (None, False, an
    empty list) or the help already names it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, []) or "default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """Any finite number."""
    return _number(text)


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def at_least(low: float) -> Callable[[str], float]:
    """A finite number >= ``low``."""

    def check(text: str) -> float:
        value = _number(text)
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low:g}, got {text!r}")
        return value

    check.__name__ = f"number >= {low:g}"
    return check


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def seed(text: str) -> int:
    """A random generator's seed: an integer >= 0 (numpy's ``default_rng``)."""
    value = _integer(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is an integer >= 0, got {text!r}")
    return value


def tcp_port(text: str) -> int:
    """A TCP port to connect to: 1..65535."""
    value = _integer(text)
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a TCP port is 1..65535, got {text!r}")
    return value


def goal_point(text: str) -> tuple[float, float]:
    """``X,Y`` in metres, both finite."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"wants X,Y in metres, got {text!r}")
    try:
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"wants X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"wants finite X,Y in metres, got {text!r}")
    return x, y
