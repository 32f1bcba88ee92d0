#!/usr/bin/env bash
# Wheels that ../shared/device/stage.sh leaves out but the project imports on the GPU machine:
# moocore's dependencies cffi (with pycparser) and platformdirs. Writes .devstack/c (ignored by git).
# On the GPU machine, after install.sh:
#   python -m pip install -q --no-deps --target /tmp/site .devstack/c/*.whl   (carry [".devstack/c"])
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p .devstack/c
pip download -q --only-binary=:all: --python-version 3.12 --platform manylinux2014_x86_64 --no-deps \
  -d .devstack/c cffi==2.0.0 pycparser==3.12 platformdirs==4.14.10
ls .devstack/c
