#!/usr/bin/env bash
# Sets up navaid on Debian 12 with Python 3.11: system packages (when run as root), a virtual
# environment in .venv, and navaid with its built-in plugins installed (editable) into it.
set -euo pipefail
cd "$(dirname "$0")/.."

SYSTEM_PACKAGES=(
  libusb-1.0-0   # open3d 0.20 imports only with it
  libopenni2-0   # OpenNI2 runtime and drivers (Xtion, Dummy device, .oni files)
  libgl1 libgomp1
  espeak-ng      # speech output
  ffmpeg         # MP4 sinks
  chromium       # headless browser test of the MJPEG page
  sox            # measuring synthesised speech in tests
  gcc            # the SR4000 stand-in library the tests build
)
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  missing=()
  for p in "${SYSTEM_PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing system packages: ${missing[*]}" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  fi
else
  echo "setup: not root: assuming these Debian packages are installed: ${SYSTEM_PACKAGES[*]}" >&2
fi

PYTHON=${PYTHON:-$(command -v python3.11 || command -v python3)}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $PYTHON" >&2
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip "setuptools>=68" wheel
.venv/bin/python -m pip install -q -e ".[test,bench,cluster]"
echo "setup: ready (.venv/bin/navaid)" >&2
