#!/usr/bin/env bash
# Issue 11's simulation benchmark (not run in CI), after scripts/grounding_benchmark.sh (its
# build and LangPartGPD models): trains the PointNetGPD-style scorer on the part-wise and
# object-wise train splits with the manifest's [grasp_score], then runs Table IV on each
# test split twice: with the learned grounding model and scorer, and with the ORACLE region
# and the analytic quality score (the upper bound of the detection and execution side).
# Partial views, the closing-region sampler, trials on the view's table. About 22 minutes on
# a 2-core CPU (2026-12-21; an estimate from that day's train-scorer and benchmark runs).
# Tables land in bench-results/grasp-table4-{learned,oracle}-SPLIT.txt, every instruction's
# outcome in build/NAME-models/grasp-table4-{learned,oracle}-SPLIT.json.
# A scorer folder with a finished checkpoint resumes and trains nothing: move it aside to
# retrain (the benchmark reads its best/ epoch).
#
# Usage: bash scripts/grasp_benchmark.sh [MANIFEST]
set -euo pipefail
cd "$(dirname "$0")/.."
manifest=${1:-manifests/grounding.toml}
name=$(sed -n 's/^name = "\(.*\)"/\1/p' "$manifest" | head -1)
data=build/$name
models=build/$name-models
bin=${LANGSHAPE_BIN:-target/release/langshape}

if [ -z "${LANGSHAPE_BIN:-}" ]; then
  bash scripts/setup.sh
  cargo build --release -p langshape
fi
mkdir -p bench-results
for split in part_wise object_wise; do
  if [ ! -d "$models/langpartgpd-$split" ]; then
    echo "no $models/langpartgpd-$split: run scripts/grounding_benchmark.sh first" >&2
    exit 1
  fi
  "$bin" train-scorer "$manifest" --data "$data" --split-mode "$split" \
    --out "$models/scorer-$split" 2>&1 | tr '\r' '\n' | grep -v ' examples$' | tee "$models/scorer-$split.log"
  "$bin" benchmark-grasping "$manifest" --data "$data" --split-mode "$split" \
    --grounding "$models/langpartgpd-$split/best" --scorer "$models/scorer-$split" \
    --json "$models/grasp-table4-learned-$split.json" | tee "bench-results/grasp-table4-learned-$split.txt"
  "$bin" benchmark-grasping "$manifest" --data "$data" --split-mode "$split" \
    --json "$models/grasp-table4-oracle-$split.json" | tee "bench-results/grasp-table4-oracle-$split.txt"
done
