"""Layers that hold: the data, render and export layers load without the solver's numba."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.render_scenes import REPO

PROBE = """
import importlib, json, pkgutil, sys
loaded = {}
for package in ("realtime.model", "realtime.render", "realtime.export"):
    root = importlib.import_module(package)
    for info in pkgutil.iter_modules(root.__path__, package + "."):
        importlib.import_module(info.name)
        loaded[info.name] = sorted(m for m in ("numba", "realtime.solver") if m in sys.modules)
print(json.dumps(loaded))
"""


def test_model_render_and_export_import_without_numba():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    assert {"realtime.model.motion", "realtime.render.sceneview", "realtime.export.usd"} <= set(
        loaded)
    heavy = {name: mods for name, mods in loaded.items() if mods}
    assert not heavy, f"these imports pull in the solver or numba: {heavy}"
