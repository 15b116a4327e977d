#!/usr/bin/env bash
# Installs what handcal needs on a fresh Debian machine: system packages for Qt, a venv, the package.
# Usage: bash .ci/setup.sh [extra]     (extra: "test" adds pytest, pytest-qt, hypothesis and opensim)
set -euo pipefail
cd "$(dirname "$0")/.."
APT_PACKAGES="libglib2.0-0 libegl1 libgl1 libgl1-mesa-dri libx11-6 libdbus-1-3 libfontconfig1 libfreetype6
 libxkbcommon0 libxkbcommon-x11-0 libxcb-cursor0 libxcb-icccm4 libxcb-image0 libxcb-keysyms1
 libxcb-render-util0 libxcb-render0 libxcb-shape0 libxcb-util1 libxcb-xkb1 xvfb xauth"
missing=$(dpkg-query -W -f='${Package} ${Status}\n' $APT_PACKAGES 2>/dev/null | grep -v 'install ok installed' | cut -d' ' -f1 || true)
if [ -n "$missing" ] || ! dpkg-query -W $APT_PACKAGES >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $APT_PACKAGES >/dev/null
fi
PY=${PYTHON:-python3}
if ! command -v "$PY" >/dev/null 2>&1 || ! "$PY" -c "import venv, ensurepip" >/dev/null 2>&1; then
  # a bare Debian has python3 without venv/ensurepip (packaged separately)
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends python3 python3-venv >/dev/null
fi
"$PY" -c "import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)" || {
  echo "handcal needs Python >= 3.11 (found $("$PY" --version 2>&1)); set PYTHON=/path/to/python3.11" >&2; exit 1; }
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
if [ "${1:-}" = "test" ]; then
  .venv/bin/python -m pip install -q -e ".[test,opensim]"
else
  .venv/bin/python -m pip install -q -e .
fi
