#!/usr/bin/env bash
# Issue 11's best measured configuration (not run in CI), per split mode: the LangPartGPD
# grounding model with batch norm (manifests/grounding-bn.toml, `--epochs` EPOCHS, 24 by
# default; the scorer and the benchmark read manifests/grounding.toml), its Table I, the PointNetGPD-style scorer trained on the detector's own
# candidates (`train-scorer --examples detected`), and Table IV with both. It reads the
# build of manifests/grounding.toml (build/grounding; `scripts/grounding_benchmark.sh`
# makes it, or `langshape build manifests/grounding.toml --out build/grounding`, about 3
# minutes) and needs none of that script's models.
#
# On a 2-core CPU a split takes 50-70 minutes of grounding training (24 epochs of 130-185 s
# with the machine to itself; 2026-12-21 part-wise, 2026-12-22 object-wise), about 28 of
# scorer training and 4 of benchmark. Every step resumes: a killed
# run goes on from its last finished epoch, and a finished model trains nothing (but
# train-scorer detects and tries the validation split's examples again to report, and a
# checkpoint from before 2026-12-22 the train split's too, about 5 minutes; the grounding
# model's sentences are encoded again, under a minute). The
# grounding model's learning rate is constant, so EPOCHS=N gives the first N epochs of the
# 24-epoch run (the best validation epoch so far is the one evaluated).
# Tables land in bench-results/grounding-table1-bn-eN-SPLIT.{txt,json} and
# bench-results/grasp-table4-learned-detected-bn-eN-SPLIT.txt (and its -breakdown.txt from
# scripts/table4_breakdown.py: failure reasons, region precision), every instruction's
# outcome in build/grounding-models/grasp-table4-learned-detected-bn-eN-SPLIT.json.
#
# OCCLUDED=1 trains the scorer and runs Table IV with manifests/grounding-occluded.toml (the
# detector's occlusion-aware hand check; the grounding model is the same): the scorer in
# build/grounding-models/scorer-detected-occ-SPLIT, the tables tagged occ-bn-eN-SPLIT.
#
# DETECT_MANIFEST=FILE DETECT_TAG=T does the same with any manifest's [grasp_detect] (a copy
# of manifests/grounding.toml with other keys in that section): the scorer in
# scorer-detected-T-SPLIT, the tables tagged T-bn-eN-SPLIT. OCCLUDED=1 is
# DETECT_MANIFEST=manifests/grounding-occluded.toml DETECT_TAG=occ.
#
# Usage: [EPOCHS=N] [OCCLUDED=1 | DETECT_MANIFEST=FILE DETECT_TAG=T] bash scripts/grasp_benchmark_bn.sh [SPLIT...]
#        (default splits: part_wise object_wise)
set -euo pipefail
cd "$(dirname "$0")/.."
manifest=manifests/grounding-bn.toml
data=build/grounding
models=build/grounding-models
epochs=${EPOCHS:-24}
bin=${LANGSHAPE_BIN:-target/release/langshape}
splits=("$@")
detect_manifest=manifests/grounding.toml
occ=
if [ -n "${OCCLUDED:-}" ]; then
  detect_manifest=manifests/grounding-occluded.toml
  occ=occ-
fi
if [ -n "${DETECT_MANIFEST:-}" ]; then
  if [ -n "${OCCLUDED:-}" ] || [ -z "${DETECT_TAG:-}" ]; then
    echo "DETECT_MANIFEST needs DETECT_TAG (the name of its scorer and tables) and no OCCLUDED" >&2
    exit 2
  fi
  detect_manifest=$DETECT_MANIFEST
  occ=$DETECT_TAG-
fi
if [ ${#splits[@]} -eq 0 ]; then splits=(part_wise object_wise); fi

if [ -z "${LANGSHAPE_BIN:-}" ]; then
  bash scripts/setup.sh
  cargo build --release -p langshape
fi
if [ ! -d "$data" ]; then
  echo "no $data: run \`$bin build manifests/grounding.toml --out $data\` first" >&2
  exit 1
fi
mkdir -p "$models" bench-results
for split in "${splits[@]}"; do
  grounding=$models/langpartgpd-bn-$split
  scorer=$models/scorer-detected-$occ$split
  tag=${occ}bn-e$epochs-$split
  t0=$(date +%s)
  "$bin" train-grounding "$manifest" --data "$data" --method langpartgpd --split-mode "$split" \
    --epochs "$epochs" --out "$grounding" 2>&1 | tr '\r' '\n' | grep -v ' examples ' \
    | tee -a "$models/langpartgpd-bn-$split.log"
  echo "grounding $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times-bn.txt"
  "$bin" eval "$data" --model "$grounding" --table I --paper \
    --json "bench-results/grounding-table1-bn-e$epochs-$split.json" \
    | tee "bench-results/grounding-table1-bn-e$epochs-$split.txt"
  t0=$(date +%s)
  "$bin" train-scorer "$detect_manifest" --data "$data" --split-mode "$split" --examples detected \
    --out "$scorer" 2>&1 | tr '\r' '\n' | grep -v ' examples$' | tee -a "$scorer.log"
  echo "scorer $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times-bn.txt"
  t0=$(date +%s)
  "$bin" benchmark-grasping "$detect_manifest" --data "$data" --split-mode "$split" \
    --grounding "$grounding/best" --scorer "$scorer" \
    --json "$models/grasp-table4-learned-detected-$tag.json" \
    | tee "bench-results/grasp-table4-learned-detected-$tag.txt"
  echo "benchmark $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times-bn.txt"
  python3 scripts/table4_breakdown.py "$models/grasp-table4-learned-detected-$tag.json" \
    | tee "bench-results/grasp-table4-learned-detected-$tag-breakdown.txt"
done
