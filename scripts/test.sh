#!/usr/bin/env bash
# Set up a virtual environment with assetkit, its test extras and Blender as a Python module
# (from PyPI), then run the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${ASSETKIT_VENV:-.venv}"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
PY="$VENV/bin/python"
"$PY" -m pip install -q --disable-pip-version-check -e ".[test]"
# Blender as a Python module (the `render` extra) for the rendering tests and the tests that import
# catalogs into Blender. --no-deps: bpy's metadata pins numpy<2, which would downgrade the numpy
# everything else needs; bpy runs with numpy 2. bpy 5.0.1 exists for Python 3.11 only: elsewhere
# the install fails, and the Blender tests skip saying so.
if ! "$PY" -c "import importlib.util, sys; sys.exit(importlib.util.find_spec('bpy') is None)" 2>/dev/null; then
  ("$PY" -m pip install -q --disable-pip-version-check --no-deps "bpy==5.0.1" \
    && "$PY" -m pip install -q --disable-pip-version-check zstandard requests cython) \
    || echo "bpy could not be installed; the Blender tests will skip"
fi
exec "$PY" -m pytest -q "$@"
