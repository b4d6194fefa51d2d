#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Installs the Debian 12 packages labelpose needs to build, test and run (needs root or sudo).
set -euo pipefail
packages=(
  g++ cmake ninja-build pkg-config clang-format clang-tidy clang libclang-rt-14-dev
  libopencv-dev libpng-dev libeigen3-dev libaravis-dev aravis-tools libusb-1.0-0-dev
  libmodbus-dev libspdlog-dev libyaml-cpp-dev libsystemd-dev catch2 libcpp-httplib-dev nlohmann-json3-dev
  libjemalloc-dev
  mbpoll python3-pymodbus python3-serial-asyncio iproute2 systemd
  prometheus-cpp-dev python3-prometheus-client chromium
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
# Without recommends. python3-pymodbus 3.0.0 only recommends python3-serial-asyncio but imports it
# in `pymodbus.client` for TCP clients too, hence it is in the list above.
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
