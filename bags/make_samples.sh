#!/usr/bin/env bash
# Rebuilds the sample bags in bags/ (see bags/README.md):
#   barkour_lockstep.mcap: the start of the demo's run (the adapted Barkour
#   course, seed 1, 0.6 m/s): the sim driver, the policy node with the
#   shipped model and the course node, all in lock-step, every topic, from
#   the course's reset of the sim on (bags/trim_to_run.py says why).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo build --quiet --bin acro
A="${CARGO_TARGET_DIR:-target}/debug/acro"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-47}" ACRO_LOG="${ACRO_LOG:-warn}"
model=policy_models/paper_cpu_avg_7400_8000/policy.onnx
course=launch_configs/courses/barkour_adapted.toml
scratch="$(mktemp -d)"
# The sim first (lock-step: it repeats its first sensor set until driven),
# the recorder once it has found the sim's topics, then the policy and the
# course node together, as the demo's launch starts them.
"$A" sim --mode lockstep --course "$course" --seed 1 --duration 15 &
sim=$!
sleep 1
"$A" bag record --all -o "$scratch/recorded.mcap" &
recorder=$!
sleep 2
"$A" policy --mode lockstep --model "$model" &
policy=$!
"$A" course --course "$course" --seed 1 --speed 0.6 --runs 1 --output-dir "$scratch/course" &
course_node=$!
wait "$sim"
sleep 1
kill -INT "$policy" "$recorder" "$course_node"
wait "$policy" "$recorder" || true
wait "$course_node" 2>/dev/null || true
.venv/bin/python bags/trim_to_run.py "$scratch/recorded.mcap" bags/barkour_lockstep.mcap
rm -rf "$scratch"
"$A" bag info bags/barkour_lockstep.mcap
