#!/usr/bin/env bash
# Installs what arrest needs at run and test time on Debian/Ubuntu: the software Vulkan driver
# (lavapipe) for headless rendering, the X libraries and Xvfb for the viewer, ffmpeg for MP4, and
# the official Rerun SDK (Python) that the tests use to read `.rrd` recordings back, and OVITO's
# Python module that they use to read `--dump` trajectories back.
# Idempotent; uses sudo when not run as root.
set -euo pipefail
cd "$(dirname "$0")"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

PACKAGES=(mesa-vulkan-drivers libvulkan1 libegl1 libegl-mesa0 libgl1-mesa-dri
  libx11-6 libx11-xcb1 libxcursor1 libxi6 libxrandr2 libxkbcommon0 libxkbcommon-x11-0
  libfontconfig1 libwayland-client0 xvfb xauth ffmpeg python3-venv)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The Rerun SDK pinned to the version of the `rerun` crate (0.36.3), in a local venv.
if [ ! -x .venv/bin/rerun ]; then
  python3 -m venv .venv
  .venv/bin/pip install -q "rerun-sdk==0.36.3"
  .venv/bin/rerun analytics disable >/dev/null 2>&1 || true
fi
# OVITO's Python module, which the tests use to read `--dump` trajectories back.
if ! .venv/bin/python -c "import ovito" >/dev/null 2>&1; then
  .venv/bin/pip install -q "ovito==3.17.2"
fi
