"""Functions fit on a screen: none in ``arcos``, ``emulator``, ``controller`` or ``numerics`` is over 60 lines,
docstring included, or 80 in a module of compiled kernels (numba loops read best whole)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("arcos", "emulator", "controller", "numerics")
KERNEL_MODULES = {"emulator/kernels.py", "controller/planner/kernel.py"}
MAX_LINES, MAX_KERNEL_LINES = 60, 80


def long_functions(path: Path, limit: int) -> list[str]:
    """``name:first line (lines)`` of every function or method in ``path`` longer than ``limit`` lines."""
    tree = ast.parse(path.read_text(), str(path))
    return [f"{n.name}:{n.lineno} ({n.end_lineno - n.lineno + 1})" for n in ast.walk(tree)
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.end_lineno is not None
            and n.end_lineno - n.lineno + 1 > limit]


def test_the_check_sees_a_long_function(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text("def f():\n" + "    x = 1\n" * 60 + "\n\ndef g():\n    return 1\n")
    assert long_functions(f, MAX_LINES) == ["f:1 (61)"]


@pytest.mark.parametrize("path", [p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_function_is_longer_than_a_screen(path: Path) -> None:
    limit = MAX_KERNEL_LINES if str(path.relative_to(ROOT)) in KERNEL_MODULES else MAX_LINES
    assert not long_functions(path, limit)
