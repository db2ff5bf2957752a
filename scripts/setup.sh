#!/usr/bin/env bash
# Idempotent project set-up: a project-local Python environment (.venv) with the
# independent peers the tests talk to (Cyclone DDS, rosbags, mcap, onnx).
# Both README commands call this; a second run costs a second or two.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
stamp="$venv/.acro-setup-v1"
requirements="$root/tests/peers/requirements.txt"

if [ ! -f "$stamp" ] || [ "$requirements" -nt "$stamp" ]; then
  echo "setup: creating Python environment in $venv" >&2
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --upgrade pip
  "$venv/bin/python" -m pip install --quiet -r "$requirements"
  touch "$stamp"
fi

# libtorch for the trainer (acro-train), from the torch wheel: ~4 GB, about
# two minutes. ACRO_NO_TORCH=1 skips it (then only the trainer cannot build).
torch_requirements="$root/trainer/requirements.txt"
torch_stamp="$venv/.acro-torch-v1"
if [ -z "${ACRO_NO_TORCH:-}" ] && { [ ! -f "$torch_stamp" ] || [ "$torch_requirements" -nt "$torch_stamp" ]; }; then
  echo "setup: installing libtorch (PyPI torch wheel) for the trainer" >&2
  "$venv/bin/python" -m pip install --quiet -r "$torch_requirements"
  touch "$torch_stamp"
fi

# ONNX Runtime for the policy node (ort load-dynamic): the shared library
# that ships inside the onnxruntime wheel, copied where the binary looks.
ort_dir="$root/.cache/onnxruntime"
if [ ! -e "$ort_dir/libonnxruntime.so" ]; then
  lib=$(ls "$venv"/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* 2>/dev/null | head -n 1)
  if [ -z "$lib" ]; then
    echo "setup: onnxruntime wheel has no libonnxruntime.so" >&2
    exit 1
  fi
  mkdir -p "$ort_dir"
  cp "$lib" "$ort_dir/"
  ln -sf "$(basename "$lib")" "$ort_dir/libonnxruntime.so"
fi
