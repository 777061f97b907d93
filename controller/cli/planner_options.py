"""The planner options of ``drive``, ``run`` and ``suite`` (docs/planner.md, "Presets and settings"): ``--planner``,
``--preset`` and ``--set KEY=VALUE``, checked when the command line is read (exit 2 with the key and reason)."""

from __future__ import annotations

import argparse

from controller.planner import PRESETS, PlannerConfig, SettingsError, apply_overrides, planner_factory
from controller.planner.overrides import parse_set

__all__ = ["add_planner_arguments", "planner_name", "setting"]


def planner_name(text: str) -> str:
    """``--planner``: a built-in name or ``package.module:Class`` that can be imported."""
    try:
        planner_factory(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text


def setting(text: str) -> tuple[str, str]:
    """``--set KEY=VALUE``: the key must exist and the value suit it (checked against the dcf2 settings)."""
    try:
        key, value = parse_set(text)
        apply_overrides(PlannerConfig(), {key: value})
    except SettingsError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return key, value


def add_planner_arguments(p: argparse.ArgumentParser, *, several: bool = False) -> None:
    """The three options; with ``several`` (``suite``) ``--planner`` and ``--preset`` take several names."""
    nargs = "+" if several else None
    p.add_argument("--planner", type=planner_name, nargs=nargs, default=["dcf2"] if several else "dcf2",
                   metavar="NAME", help="dcf2 (default), dvsf2, or package.module:Class (controller.planner.Planner)")
    p.add_argument("--preset", choices=sorted(PRESETS), nargs=nargs, default=None,
                   help="named settings: paper (eqs. 4-19 as written), paper-dvsf2 (the same, parameters fixed), "
                        "dcf2, dvsf2 (default: the planner's own)")
    p.add_argument("--set", dest="overrides", type=setting, action="append", default=[], metavar="KEY=VALUE",
                   help="override one setting, e.g. evasion.danger_radius=0.3 or pso.particles=32 (repeatable; "
                        "docs/planner.md lists the keys)")

