#!/usr/bin/env bash
# Set up a machine for the program and its tests: the Debian packages they need (Mesa's
# EGL and GL drivers, Xvfb for window tests, Node.js for the glTF validator, Slurm and
# munge for the farm test, which starts its own single-node cluster) when missing,
# a virtual environment in .venv with the project and its test tools, and the validator.
# Safe to run again: it only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(libegl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0 libgl1 xvfb xauth xdotool
          slurm-wlm munge)
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)
missing=()
for pkg in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" \
        || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing Debian packages: ${missing[*]}"
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null
fi

python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    echo "setup: creating .venv"
    "$python" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[test]'

if [ -f tools/gltf-validator/package-lock.json ] && [ ! -d tools/gltf-validator/node_modules ]; then
    echo "setup: installing the Khronos glTF validator"
    npm ci --silent --prefix tools/gltf-validator >/dev/null
fi
echo "setup: ready"
