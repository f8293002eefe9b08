#!/usr/bin/env bash
# System libraries the Python wheels load at run time (Debian/Ubuntu):
#   libusb-1.0-0  open3d's pybind module links it (open3d: the dev extra, for the tests)
#   libosmesa6    MuJoCo off-screen rendering on the CPU (MUJOCO_GL=osmesa)
#   libgl1        OpenGL loader used by PyOpenGL
#   libgomp1      OpenMP runtime of open3d and coacd
# Installs only what is missing; needs root (or sudo) the first time.
set -euo pipefail
need=()
for pair in "libusb-1.0.so.0:libusb-1.0-0" "libOSMesa.so.8:libosmesa6" "libGL.so.1:libgl1" "libgomp.so.1:libgomp1"; do
  lib=${pair%%:*}; pkg=${pair#*:}
  ldconfig -p 2>/dev/null | grep -q "$lib" || need+=("$pkg")
done
[ ${#need[@]} -eq 0 ] && exit 0
echo "installing system packages: ${need[*]}"
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
