#!/usr/bin/env bash
# Trains the paper's two image networks of the default box (`make paper-models`; the recipe's 150
# epochs need an accelerator, about 8 h on a 2-core CPU): simulates 20 days of box 0 (315 drops a
# day), builds the data set, trains the RGB and the depth network side by side (one CPU thread each,
# or the accelerator Lightning finds) with day 19 held out for test, evaluates both on it against the
# baselines, and exports the two bundles and their metrics into OUT_DIR/bundles (not models/: only
# networks that beat the baselines ship). An interrupted run resumes from its last checkpoint in
# OUT_DIR (the epoch counts are totals).
#   usage: models/reproduce_paper.sh [OUT_DIR (out/paper)] [RGB_EPOCHS (150)] [DEPTH_EPOCHS (150)]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/paper}
declare -A epochs=([rgb]=${2:-150} [depth]=${3:-150})
boombox=${BOOMBOX:-.venv/bin/boombox}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1

data=$("$boombox" dataset --simulate 20 --seed 0 --drops 315 --out "$out/cache" --quiet | tee /dev/stderr | sed -n 's/^data set: //p')
pids=()
for target in rgb depth; do
    resume=()
    [[ -f "$out/$target/checkpoints/last.ckpt" ]] && resume=(--resume)
    "$boombox" train --arch paper --data "$data" --target "$target" --out "$out/$target" --epochs "${epochs[$target]}" \
        --split session --test session_019 --threads 1 --no-progress "${resume[@]}" > "$out/train_$target.log" 2>&1 &
    pids+=($!)
done
for pid in "${pids[@]}"; do
    wait "$pid" || { echo "training failed: see $out/train_*.log" >&2; exit 1; }
done
mkdir -p "$out/bundles"
"$boombox" evaluate --run "$out/rgb" "$out/depth" --data "$data" --split test --json "$out/bundles/metrics_paper.json"
"$boombox" export --run "$out/rgb" --out "$out/bundles/boombox_rgb.onnx"
"$boombox" export --run "$out/depth" --out "$out/bundles/boombox_depth.onnx"
