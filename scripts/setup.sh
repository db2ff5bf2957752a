#!/usr/bin/env bash
# Idempotent project set-up, by need: a project-local Python environment
# (.venv) with ONNX Runtime for the main job (`setup.sh runtime`), the
# independent peers the tests talk to (Cyclone DDS, rosbags, mcap, onnx,
# MuJoCo; the default), and libtorch for the trainer (ACRO_WITH_TORCH=1).
# A second run costs a second or two.
#
# ACRO_SETUP_ROOT=<dir> puts the environment (<dir>/.venv) and the copied
# libraries (<dir>/.cache/) there instead of in the checkout, in the same
# layout: the set-up test (tests/setup_script.rs) installs into a fresh
# temporary root this way.
set -euo pipefail
# Never exit silently: name the command and the line that failed.
trap 'status=$?; echo "setup: FAILED (exit $status) at scripts/setup.sh:$LINENO: $BASH_COMMAND" >&2; exit $status' ERR
checkout="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
root="${ACRO_SETUP_ROOT:-$checkout}"
mkdir -p "$root"
venv="$root/.venv"
stamp="$venv/.acro-setup-v1"
requirements="$checkout/tests/peers/requirements.txt"
# The first match of a glob, or nothing: `ls` of a glob with no match exits
# 2, which under `set -e` ended this script silently (issue 53).
first_match() {
  local path
  for path in "$@"; do
    [ -e "$path" ] && { printf '%s\n' "$path"; return 0; }
  done
  return 0
}
skip() { echo "setup: skipping $1" >&2; }

# What to set up: `runtime` (the main job: only ONNX Runtime, whose wheel
# carries the library the policy node loads, ~20 MB) or, by default, every
# test peer as well.
need="${1:-peers}"
case "$need" in
  runtime | peers) ;;
  *) echo "setup: unknown mode '$need' (runtime or peers)" >&2; exit 2 ;;
esac
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating Python environment in $venv" >&2
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --upgrade pip
fi
if [ "$need" = runtime ]; then
  runtime_stamp="$venv/.acro-runtime-v1"
  if [ ! -f "$stamp" ] && { [ ! -f "$runtime_stamp" ] || [ "$requirements" -nt "$runtime_stamp" ]; }; then
    echo "setup: installing ONNX Runtime (the main job's only Python package)" >&2
    "$venv/bin/python" -m pip install --quiet "$(grep -E '^onnxruntime==' "$requirements")"
    touch "$runtime_stamp"
  fi
elif [ ! -f "$stamp" ] || [ "$requirements" -nt "$stamp" ]; then
  echo "setup: installing the test peers into $venv" >&2
  "$venv/bin/python" -m pip install --quiet -r "$requirements"
  touch "$stamp"
fi

# libtorch for the trainer (acro-train), from the torch wheel: ~4 GB, about
# two minutes, only where it is needed: ACRO_WITH_TORCH=1, which the
# trainer's commands (scripts/train, scripts/campaign) and the whole test
# suite (scripts/test) set. The demo and the nodes never need it.
torch_requirements="$checkout/trainer/requirements.txt"
torch_stamp="$venv/.acro-torch-v1"
if [ -n "${ACRO_WITH_TORCH:-}" ] && { [ ! -f "$torch_stamp" ] || [ "$torch_requirements" -nt "$torch_stamp" ]; }; then
  echo "setup: installing libtorch (PyPI torch wheel) for the trainer" >&2
  "$venv/bin/python" -m pip install --quiet -r "$torch_requirements"
  touch "$torch_stamp"
elif [ -z "${ACRO_WITH_TORCH:-}" ] && [ ! -f "$torch_stamp" ]; then
  skip "libtorch: only the trainer needs it (ACRO_WITH_TORCH=1; scripts/test and scripts/train set it)"
fi

# ONNX Runtime for the policy node (ort load-dynamic): the shared library
# that ships inside the onnxruntime wheel, copied where the binary looks.
ort_dir="$root/.cache/onnxruntime"
if [ ! -e "$ort_dir/libonnxruntime.so" ]; then
  lib=$(first_match "$venv"/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.*)
  if [ -z "$lib" ]; then
    echo "setup: onnxruntime wheel has no libonnxruntime.so" >&2
    exit 1
  fi
  mkdir -p "$ort_dir"
  cp "$lib" "$ort_dir/"
  ln -sf "$(basename "$lib")" "$ort_dir/libonnxruntime.so"
fi
# MuJoCo for the sim-to-sim engine (`engine = "mujoco"`): the shared library
# inside the mujoco wheel (a test peer), copied where acro_physics loads it
# at run time (or set MUJOCO_DYLIB_PATH). The nodes never need it on rapier.
# A new wheel version (its library's name carries it) replaces the copy.
mujoco_dir="$root/.cache/mujoco"
lib=$(first_match "$venv"/lib/python3*/site-packages/mujoco/libmujoco.so.*)
if [ -z "$lib" ] && [ "$need" = runtime ]; then
  skip "MuJoCo: the main job runs on rapier; the test peers bring it (scripts/setup.sh without 'runtime')"
elif [ -z "$lib" ]; then
  echo "setup: the mujoco wheel has no libmujoco.so" >&2
  exit 1
elif [ ! -e "$mujoco_dir/$(basename "$lib")" ]; then
  rm -rf "$mujoco_dir"
  mkdir -p "$mujoco_dir"
  cp "$lib" "$mujoco_dir/"
  ln -sf "$(basename "$lib")" "$mujoco_dir/libmujoco.so"
fi
# Headless OpenGL for MuJoCo's renderer (`acro render`, `acro eval --render`
# and their test): Mesa's EGL with its software rasteriser, from Debian.
# Installed only where missing, and only for the test peers.
if [ "$need" != peers ]; then
  skip "Mesa's EGL: only MuJoCo's renderer (acro render and its test) needs it"
elif [ ! -e /usr/lib/x86_64-linux-gnu/libEGL_mesa.so.0 ]; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    echo "setup: installing Mesa's EGL (libegl1, libegl-mesa0, libgl1-mesa-dri) for the renderer" >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null \
      || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null; }
  else
    skip "Mesa's EGL: not root or no apt-get; install libegl1 libegl-mesa0 libgl1-mesa-dri for acro render"
  fi
fi
# The Foxglove WebSocket client that tests `acro view` (tests/viewer.rs):
# @foxglove/ws-protocol and @foxglove/rosmsg2-serialization from npm, pinned
# by tests/foxglove_client/package-lock.json, run under Node.js (Debian's
# nodejs and npm where the machine has none).
if [ "$need" != peers ]; then
  skip "npm and the Foxglove client: only the viewer's test needs them"
else
  if ! command -v npm >/dev/null && command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    echo "setup: installing Node.js and npm (Debian) for the Foxglove client test" >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm >/dev/null \
      || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm >/dev/null; }
  fi
  client="$checkout/tests/foxglove_client"
  if [ "$client/package-lock.json" -nt "$client/node_modules/.package-lock.json" ] || [ ! -d "$client/node_modules" ]; then
    (cd "$client" && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
  fi
fi
