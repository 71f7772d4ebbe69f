#!/usr/bin/env bash
# One-time set-up, run by `make lab` / `make test` when needed: OS packages (where we have the
# rights), a Python 3.11 virtual environment, and the project with everything it uses.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}

# --- OS packages (Debian): open3d needs libusb-1.0-0 at import time; the real-browser tests
# drive Debian's chromium (never a browser download); the export tests read every mesh back with
# assimp (assimp-utils) ------------------------------------------------------------------------
OS_PACKAGES="libusb-1.0-0 chromium assimp-utils"
missing=""
for pkg in $OS_PACKAGES; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing="$missing $pkg"
done
if [ -n "$missing" ]; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    echo "setup: installing OS packages:$missing"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
  elif command -v apt-get >/dev/null && command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
    sudo apt-get update -qq >/dev/null
    sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
  else
    echo "setup: warning: cannot install OS packages ($missing); install them yourself (see ENVIRONMENT.md)" >&2
  fi
fi

# --- Python 3.11 (pybullet 3.2.7 ships wheels up to CPython 3.11) ----------------------------
PY=""
for cand in "${PYTHON:-}" python3.11 python3; do
  [ -n "$cand" ] || continue
  if command -v "$cand" >/dev/null && "$cand" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    PY=$cand; break
  fi
done
if [ -z "$PY" ]; then
  echo "setup: error: Python 3.11 is required (pybullet wheels); set PYTHON=/path/to/python3.11" >&2
  exit 1
fi
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
# setuptools prints a notice on every editable install ("folders ... with the same name as your
# package may take precedence"): that is the point of an editable install here, so exactly that
# notice is silenced (ENVIRONMENT.md); every other warning still shows
PYTHONWARNINGS="ignore:Editable installation" \
  "$VENV/bin/python" -m pip install -q -e ".[all,test]" 2>&1 | grep -v "^WARNING: Location" || true
"$VENV/bin/python" -c "import workbench, numpy, shapely, trimesh, pybullet, open3d, meshcat, plotly, ipywidgets, rhino3dm, ifcopenshell" \
  || { echo "setup: error: the environment is incomplete (see the messages above)" >&2; exit 1; }
# numba compiles the perception kernels on first use (~15 s) and caches them: do it now
"$VENV/bin/python" -m workbench.warmup
# open3d's dependency dash ships a JupyterLab extension that asks for a rebuild ("Build
# Recommended" on every start); we never rebuild the lab, so turn the check off for this venv.
mkdir -p "$VENV/etc/jupyter/labconfig"
cat > "$VENV/etc/jupyter/labconfig/page_config.json" <<'JSON'
{"buildCheck": false, "buildAvailable": false}
JSON
touch "$VENV/.installed"
echo "setup: ready ($("$VENV/bin/python" --version))"
