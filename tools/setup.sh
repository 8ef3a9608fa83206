#!/bin/sh
# Installs the Debian packages srbf builds, runs and tests with; does nothing when all are present.
# Runs apt-get as root, or through sudo. (xvfb, xauth: the preview test presents to a virtual display;
# python3-matplotlib: tools/plot_study.py, which test_cli runs.)
set -eu
packages="cmake g++ pkg-config mesa-vulkan-drivers glslang-tools libvulkan-dev vulkan-validationlayers vulkan-tools
libglm-dev libopenexr-dev libtinygltf-dev libtinyobjloader-dev zlib1g-dev nlohmann-json3-dev libstb-dev libglfw3-dev libeigen3-dev liblbfgspp-dev
libcli11-dev libgtest-dev libembree-dev xvfb xauth python3-matplotlib"
missing=""
for p in $packages; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
echo "setup: installing$missing"
if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
# shellcheck disable=SC2086
$sudo apt-get install -y -qq --no-install-recommends $missing
