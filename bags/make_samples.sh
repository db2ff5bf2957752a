#!/usr/bin/env bash
# Rebuilds the sample bags in bags/ (see bags/README.md):
#   barkour_lockstep.mcap: 10 s of sim time on the adapted Barkour course, the
#   sim driver and the policy node (shipped model) in lock-step, every topic.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo build --quiet --bin acro
A="${CARGO_TARGET_DIR:-target}/debug/acro"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-47}" ACRO_LOG="${ACRO_LOG:-warn}"
"$A" sim --mode lockstep --course launch_configs/courses/barkour_adapted.toml --duration 10 &
sim=$!
"$A" bag record --all -o bags/barkour_lockstep.mcap &
recorder=$!
# The lock-step sim repeats its first sensor set until driven: start the
# policy once the recorder is subscribed, so the bag holds the whole run.
sleep 2
"$A" policy --mode lockstep --model policy_models/stand_still.onnx &
policy=$!
wait "$sim"
sleep 1
kill -INT "$policy" "$recorder"
wait "$policy" "$recorder" || true
"$A" bag info bags/barkour_lockstep.mcap
