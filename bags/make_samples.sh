#!/usr/bin/env bash
# Rebuilds the sample bags in bags/ (see bags/README.md):
#   barkour_lockstep.mcap: the first 15 s of sim time of the demo's run (the
#   adapted Barkour course, seed 1, 0.6 m/s): the sim driver, the policy node
#   with the shipped model and the course node, all in lock-step, every topic.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh runtime
cargo build --quiet --bin acro
A="${CARGO_TARGET_DIR:-target}/debug/acro"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-47}" ACRO_LOG="${ACRO_LOG:-warn}"
model=policy_models/paper_cpu_avg_7400_8000/policy.onnx
course=launch_configs/courses/barkour_adapted.toml
scratch="$(mktemp -d)"
"$A" sim --mode lockstep --course "$course" --seed 1 --duration 15 &
sim=$!
"$A" bag record --all -o bags/barkour_lockstep.mcap &
recorder=$!
# The lock-step sim repeats its first sensor set until driven: start the
# course node (which resets the sim and commands the run) and then the policy
# once the recorder is subscribed, so that the bag holds the whole run.
sleep 2
"$A" course --course "$course" --seed 1 --speed 0.6 --runs 1 --output-dir "$scratch" &
course_node=$!
sleep 1
"$A" policy --mode lockstep --model "$model" &
policy=$!
wait "$sim"
sleep 1
kill -INT "$policy" "$recorder" "$course_node"
wait "$policy" "$recorder" || true
wait "$course_node" 2>/dev/null || true
rm -rf "$scratch"
"$A" bag info bags/barkour_lockstep.mcap
