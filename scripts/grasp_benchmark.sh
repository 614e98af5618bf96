#!/usr/bin/env bash
# Table IV, the paper's simulation benchmark (not run in CI), with the best measured
# configuration, per split mode: the LangPartGPD grounding model (batch norm, EPOCHS epochs,
# 24 by default) and its Table I, the PointNetGPD-style scorer trained on the detector's own
# candidates, and Table IV with both; then Table IV with the ORACLE region and the analytic
# quality score (the upper bound of the detection and execution side). Everything comes from
# MANIFEST (default manifests/grounding.toml), whose build it reads (build/NAME; make it with
# `langshape build MANIFEST --out build/NAME`, about 3 minutes).
#
# On a 2-core CPU a split takes 50-70 minutes of grounding training (24 epochs of 130-185 s
# with the machine to itself), about 28 of scorer training and 4 per benchmark. Every step
# resumes: a killed run goes on from its last finished epoch, and a finished model trains
# nothing. The learning rate is constant, so EPOCHS=N gives the first N epochs of the
# 24-epoch run.
# Tables land in docs/results/grounding-table1-eN-SPLIT.{txt,json},
# docs/results/grasp-table4-learned-eN-SPLIT.txt (and -breakdown.txt: failure reasons, region
# precision, coverage) and docs/results/grasp-table4-oracle-SPLIT.txt (and -breakdown.txt);
# every instruction's outcome in build/NAME-models/*.json.
#
# ONLY=oracle skips the two models and runs the oracle benchmark alone (about 4 minutes a
# split): the detection and execution side, and part grounding's coverage of the part.
#
# Usage: [EPOCHS=N] [ONLY=oracle] bash scripts/grasp_benchmark.sh [MANIFEST [SPLIT...]]
#        (default splits: part_wise object_wise)
set -euo pipefail
cd "$(dirname "$0")/.."
manifest=${1:-manifests/grounding.toml}
shift || true
splits=("$@")
if [ ${#splits[@]} -eq 0 ]; then splits=(part_wise object_wise); fi
name=$(sed -n 's/^name = "\(.*\)"/\1/p' "$manifest" | head -1)
data=build/$name
models=build/$name-models
epochs=${EPOCHS:-24}
bin=${LANGSHAPE_BIN:-target/release/langshape}

if [ -z "${LANGSHAPE_BIN:-}" ]; then
  bash scripts/setup.sh
  cargo build --release -p langshape
fi
if [ ! -d "$data" ]; then
  echo "no $data: run \`$bin build $manifest --out $data\` first" >&2
  exit 1
fi
mkdir -p "$models" docs/results
only=${ONLY:-all}
case "$only" in all|oracle) ;; *) echo "ONLY=$only: use ONLY=oracle (or leave it unset)" >&2; exit 2 ;; esac
for split in "${splits[@]}"; do
  if [ "$only" = oracle ]; then
    "$bin" benchmark-grasping "$manifest" --data "$data" --split-mode "$split" \
      --json "$models/grasp-table4-oracle-$split.json" | tee "docs/results/grasp-table4-oracle-$split.txt"
    .tools/venv/bin/python scripts/table4_breakdown.py "$models/grasp-table4-oracle-$split.json" \
      | tee "docs/results/grasp-table4-oracle-$split-breakdown.txt"
    continue
  fi
  grounding=$models/langpartgpd-$split
  scorer=$models/scorer-$split
  tag=e$epochs-$split
  t0=$(date +%s)
  "$bin" train-grounding "$manifest" --data "$data" --method langpartgpd --split-mode "$split" \
    --epochs "$epochs" --out "$grounding" 2>&1 | tr '\r' '\n' | grep -v ' examples ' \
    | tee -a "$grounding.log"
  echo "grounding $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times.txt"
  "$bin" eval "$data" --model "$grounding" --table I --paper \
    --json "docs/results/grounding-table1-$tag.json" | tee "docs/results/grounding-table1-$tag.txt"
  t0=$(date +%s)
  "$bin" train-scorer "$manifest" --data "$data" --split-mode "$split" --out "$scorer" 2>&1 \
    | tr '\r' '\n' | grep -v ' examples$' | tee -a "$scorer.log"
  echo "scorer $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times.txt"
  t0=$(date +%s)
  "$bin" benchmark-grasping "$manifest" --data "$data" --split-mode "$split" \
    --grounding "$grounding/best" --scorer "$scorer" \
    --json "$models/grasp-table4-learned-$tag.json" | tee "docs/results/grasp-table4-learned-$tag.txt"
  echo "benchmark $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times.txt"
  .tools/venv/bin/python scripts/table4_breakdown.py "$models/grasp-table4-learned-$tag.json" \
    | tee "docs/results/grasp-table4-learned-$tag-breakdown.txt"
  "$bin" benchmark-grasping "$manifest" --data "$data" --split-mode "$split" \
    --json "$models/grasp-table4-oracle-$split.json" | tee "docs/results/grasp-table4-oracle-$split.txt"
  .tools/venv/bin/python scripts/table4_breakdown.py "$models/grasp-table4-oracle-$split.json" \
    | tee "docs/results/grasp-table4-oracle-$split-breakdown.txt"
done
