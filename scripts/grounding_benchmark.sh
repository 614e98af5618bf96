#!/usr/bin/env bash
# Table I, the paper's grounding benchmark (not run in CI): builds manifests/grounding.toml,
# trains Zero-grounding, Scratch-grounding and LangPartGPD on its part-wise and object-wise
# splits with the manifest's [grounding] settings (24 epochs of 600 examples), and prints the
# paper's Table I beside ours. About 5 hours on a 2-core CPU (a LangPartGPD or
# Scratch-grounding model 50-70 minutes, a Zero-grounding one a few). A trained model
# resumes (and a finished one trains nothing), so scripts/grasp_benchmark.sh reuses its
# LangPartGPD models. Figures land in
# docs/results/grounding-table1.{json,txt}; the training logs and wall times in
# build/grounding-models/.
#
# Usage: bash scripts/grounding_benchmark.sh [MANIFEST]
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
mkdir -p "$models" docs/results
start=$(date +%s)
"$bin" build "$manifest" --out "$data" --quiet
echo "build: $(( $(date +%s) - start )) s" | tee "$models/times.txt"
args=()
for split in part_wise object_wise; do
  for method in zero scratch langpartgpd; do
    out=$models/$method-$split
    t0=$(date +%s)
    # Zero-grounding trains only its segmentation network, which converges in fewer epochs
    extra=()
    if [ "$method" = zero ]; then extra=(--epochs 2); fi
    "$bin" train-grounding "$manifest" --data "$data" --method "$method" --split-mode "$split" \
      --out "$out" "${extra[@]}" 2>&1 | tr '\r' '\n' | grep -v ' examples ' | tee "$models/$method-$split.log"
    echo "$method $split: $(( $(date +%s) - t0 )) s" | tee -a "$models/times.txt"
    args+=(--model "$out")
  done
done
"$bin" eval "$data" "${args[@]}" --table I --paper --json docs/results/grounding-table1.json \
  | tee docs/results/grounding-table1.txt
echo "total: $(( $(date +%s) - start )) s" | tee -a "$models/times.txt"
cp "$models/times.txt" docs/results/grounding-times.txt
