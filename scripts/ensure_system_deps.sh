#!/usr/bin/env bash
# System libraries the Python packages cannot bring: Mesa's software EGL/OpenGL for off-screen
# rendering (llvmpipe). Installed only when missing, and only where apt-get can run as root.
set -euo pipefail
have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
missing=()
have_lib libEGL_mesa.so || missing+=(libegl-mesa0 libegl1)
have_lib libGL.so.1 || missing+=(libgl1)
[ -e /usr/lib/x86_64-linux-gnu/dri/swrast_dri.so ] || [ -e /usr/lib/x86_64-linux-gnu/dri/kms_swrast_dri.so ] || missing+=(libgl1-mesa-dri)
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  echo "encsim needs these system packages for off-screen rendering: ${missing[*]} (install them as root)" >&2
  exit 1
fi
echo "installing system packages for off-screen rendering: ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
