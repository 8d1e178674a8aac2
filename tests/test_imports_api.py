"""Imports without side effects, a light start, the pipeline table, and the public API's ``__all__``.

What a fresh interpreter imports is checked in subprocesses (this test session has imported everything).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import locmap
from locmap.pipelines import base, registry

SRC = Path(locmap.__file__).resolve().parents[1]
HEAVY = ("numpy", "scipy", "matplotlib")


def fresh(code: str) -> str:
    """stdout of ``code`` run in a fresh interpreter that imports locmap from this checkout."""
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(SRC)),
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def public_modules() -> list[str]:
    """Every module of locmap without an underscore component, but the pipeline modules (the registry and
    the package itself are in)."""
    names = ["locmap"]
    for m in pkgutil.walk_packages(locmap.__path__, "locmap."):
        if any(part.startswith("_") for part in m.name.split(".")):
            continue
        if m.name.startswith("locmap.pipelines.") and m.name != "locmap.pipelines.registry":
            continue
        names.append(m.name)
    return names


def test_importing_locmap_keeps_the_users_matplotlib_backend_and_reports_still_draw(tmp_path):
    out = fresh(
        f"""
import matplotlib, pkgutil, importlib, sys
matplotlib.use('pdf')
import locmap.pipelines
print(matplotlib.get_backend())
import locmap
for m in pkgutil.walk_packages(locmap.__path__, 'locmap.'):
    importlib.import_module(m.name)
print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)
import numpy as np
from locmap.plot import figures
from locmap.report.html import Section, write_report
xy = np.column_stack([np.arange(5.0), np.arange(5.0) ** 2])
s = Section('a', figures=[('path', figures.trajectory({{'est': xy}}, truth=xy), 'caption')])
write_report({str(tmp_path)!r}, 'title', [s])
print(matplotlib.get_backend())
"""
    )
    assert out.split() == ["pdf", "pdf", "False", "pdf"]
    assert (tmp_path / "path.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert "data:image/png;base64," in (tmp_path / "report.html").read_text()


def test_import_locmap_and_the_cli_start_import_no_numpy_nor_pipelines():
    out = fresh(
        """
import json, sys
def loaded():
    return sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'scipy', 'matplotlib', 'locmap'))
import locmap
after_import = loaded()
from locmap.cli import main
try:
    main(['--version'])
except SystemExit as e:
    assert e.code == 0
after_version = loaded()
assert main(['run', '--list']) == 0
from locmap.pipelines.registry import PIPELINES
assert list(PIPELINES) and len(PIPELINES) and 'ekf-localization' in PIPELINES  # names only: no imports
print(json.dumps([after_import, after_version, loaded()]))
"""
    )
    lines = out.splitlines()
    after_import, after_version, after_list = json.loads(lines[-1])
    assert lines[0] == f"locmap {locmap.__version__}"
    assert after_import == ["locmap", "locmap._lazy", "locmap.errors"]
    assert after_version == ["locmap", "locmap._lazy", "locmap.cli", "locmap.errors"]
    assert after_list == after_version + ["locmap.pipelines", "locmap.pipelines.registry"]
    listed = [line.split()[0] for line in lines[1:-1] if line.startswith("  ")]  # under topic headings
    assert sorted(listed) == sorted(registry.TABLE)


def test_the_registry_table_matches_every_pipeline_module():
    modules = {}
    for m in pkgutil.iter_modules(importlib.import_module("locmap.pipelines").__path__):
        module = importlib.import_module(f"locmap.pipelines.{m.name}")
        if isinstance(getattr(module, "PIPELINE", None), base.Pipeline):
            modules[m.name] = module.PIPELINE
    assert sorted(e.module for e in registry.TABLE.values()) == sorted(modules)
    for name, entry in registry.TABLE.items():
        pipeline = registry.get(name)
        assert pipeline is modules[entry.module]
        assert (pipeline.name, pipeline.summary) == (name, entry.summary)


def test_unknown_pipeline_lists_the_valid_names():
    with pytest.raises(locmap.SettingsError, match="unknown pipeline 'nope'; valid: pf-localization, "):
        registry.get("nope")


def test_subpackages_and_names_are_reachable_from_import_locmap():
    out = fresh(
        """
import types
import locmap as lm
assert isinstance(lm.localization, types.ModuleType) and lm.localization.LandmarkLocalizer
assert isinstance(lm.slam, types.ModuleType) and lm.slam.EkfSlam
assert isinstance(lm.positioning, types.ModuleType) and lm.positioning.trilaterate
assert isinstance(lm.odometry, types.ModuleType) and lm.odometry.dead_reckon
from locmap.estimation import gaussian, kalman
assert lm.Gaussian is gaussian.Gaussian and lm.kalman is kalman
assert set(lm.__all__) <= set(dir(lm))
print(sorted(n for n in lm.__all__ if getattr(lm, n) is None))
"""
    )
    assert out.strip() == "[]"
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        locmap.nope  # noqa: B018


def test_lazy_package_names_are_the_same_before_and_after_their_submodules_are_imported():
    """Importing a submodule binds its name in the package: a lazily offered function of the same name
    (``consistency`` from ``consistency.py``) would then turn into the module. Checked by comparing, for
    every name of every package, what a fresh interpreter gets first with what it gets after importing all."""
    packages = [n for n in public_modules() if hasattr(importlib.import_module(n), "__path__")]
    out = fresh(
        f"""
import importlib, json, pkgutil
def kinds():
    mods = [importlib.import_module(p) for p in {packages!r}]
    return {{m.__name__: {{n: type(getattr(m, n)).__name__ for n in m.__all__}} for m in mods}}
first = kinds()
import locmap
for m in pkgutil.walk_packages(locmap.__path__, 'locmap.'):
    importlib.import_module(m.name)
print(json.dumps([first, kinds()]))
"""
    )
    first, after = json.loads(out)
    assert first == after


@pytest.mark.parametrize("name", public_modules())
def test_every_public_module_declares_all_and_each_name_exists(name):
    module = importlib.import_module(name)
    assert isinstance(getattr(module, "__all__", None), list), f"{name} declares no __all__"
    assert len(set(module.__all__)) == len(module.__all__)
    missing = [n for n in module.__all__ if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names {missing}, which it does not have"
    tree = ast.parse(inspect.getsource(module))
    defined = [
        node.name
        for node in tree.body
        if isinstance(node, ast.FunctionDef | ast.ClassDef) and not node.name.startswith("_")
    ]
    assert set(defined) <= set(module.__all__), f"{name} leaves {set(defined) - set(module.__all__)} out"
