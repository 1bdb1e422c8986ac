"""The repository's layout: scripts run with the installed package (no sys.path edits), package code
reads no repository folder, and the scripts CI does not run still import what exists."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPT_DIRS = ("benchmarks", "validation", "docs")
PYTHON_FILES = sorted(p for d in ("warp_sph", "tests", *SCRIPT_DIRS) for p in (REPO / d).rglob("*.py"))
SCRIPTS = sorted(p for d in SCRIPT_DIRS for p in (REPO / d).rglob("*.py"))


def _trees():
    for path in PYTHON_FILES:
        yield path, ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _is_sys_path_edit(node: ast.AST) -> bool:
    """sys.path.insert(...), sys.path.append(...), sys.path[...] = ... or sys.path = ..."""
    def is_sys_path(expr):
        return (isinstance(expr, ast.Attribute) and expr.attr == "path" and isinstance(expr.value, ast.Name)
                and expr.value.id == "sys")

    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and is_sys_path(node.func.value):
        return node.func.attr in ("insert", "append", "extend")
    if isinstance(node, (ast.Assign, ast.AugAssign)):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        return any(is_sys_path(t) or (isinstance(t, ast.Subscript) and is_sys_path(t.value)) for t in targets)
    return False


def test_the_checks_see_what_they_look_for():
    assert _is_sys_path_edit(ast.parse("sys.path.insert(0, 'x')").body[0].value)
    assert _is_sys_path_edit(ast.parse("sys.path = []").body[0])
    assert not _is_sys_path_edit(ast.parse("os.path.join('a', 'b')").body[0].value)
    assert len(SCRIPTS) >= 10 and any(p.parent.name == "validation" for p in SCRIPTS)


def test_no_file_edits_sys_path():
    edits = [f"{path.relative_to(REPO)}:{node.lineno}" for path, tree in _trees() for node in ast.walk(tree)
             if _is_sys_path_edit(node)]
    assert not edits, "scripts and tests run with the installed package: " + ", ".join(edits)


def test_package_code_reads_no_repository_folder():
    """An installed wheel has no configs/, benchmarks/ or validation/ beside it."""
    found = []
    for path in sorted((REPO / "warp_sph").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and node.value in ("configs", "benchmarks", "validation", "tests"):
                found.append(f"{path.relative_to(REPO)}:{node.lineno} {node.value!r}")
    assert not found, found


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: str(p.relative_to(REPO)))
def test_scripts_import_names_that_exist(script):
    """The benchmark and validation drivers are not run by CI: at least their warp_sph imports must resolve."""
    tree = ast.parse(script.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "warp_sph":
            module = importlib.import_module(node.module)
            for alias in node.names:
                assert hasattr(module, alias.name) or importlib.util.find_spec(f"{node.module}.{alias.name}"), (
                    f"{script.name}: from {node.module} import {alias.name}")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "warp_sph":
                    importlib.import_module(alias.name)
