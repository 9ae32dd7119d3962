#!/usr/bin/env bash
# Trains the shipped model of the default box (`make models`): simulates DAYS days of box 0 (315 drops
# a day), builds the data set, trains MEMBERS pose networks (seeds 0 .. MEMBERS-1 on one split; one
# network on two CPU threads, more two at a time on one thread each; or the accelerator Lightning
# finds) with day 19 held out for test (the data-scale curve's test day), evaluates their ensemble on it
# against the baselines, and exports it as one bundle, with its metrics and reliability figure, into
# models/. An interrupted run resumes: the data set is cached and each network goes on from its last
# checkpoint in OUT_DIR.
#   usage: models/reproduce.sh [OUT_DIR (out/models)] [MEMBERS (1)] [EPOCHS (40)] [DAYS (40)]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/models}
members=${2:-1}
epochs=${3:-40}
days=${4:-40}
boombox=${BOOMBOX:-.venv/bin/boombox}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1  # torch's threads are set per run (--threads)
test_day=$(printf 'session_%03d' $(( days > 20 ? 19 : days - 1 )))
threads=$(( members == 1 ? 2 : 1 ))
started=$(date +%s)
mkdir -p "$out"

data=$("$boombox" dataset --simulate "$days" --seed 0 --drops 315 --out "$out/cache" --quiet | tee /dev/stderr | sed -n 's/^data set: //p')
echo "data set ready after $(( $(date +%s) - started )) s: $data" >&2

train() {
    local k=$1 run="$out/pose_$1" resume=()
    [[ -f "$run/checkpoints/last.ckpt" ]] && resume=(--resume)
    "$boombox" train --arch pose --data "$data" --out "$run" --seed "$k" --split-seed 0 --epochs "$epochs" \
        --split session --test "$test_day" --threads "$threads" --no-progress "${resume[@]}" > "$out/train_pose_$k.log" 2>&1
}
runs=()
for ((k = 0; k < members; k += 2)); do
    pids=()
    for j in $k $((k + 1)); do
        (( j < members )) || continue
        train "$j" & pids+=($!)
        runs+=("$out/pose_$j")
    done
    for pid in "${pids[@]}"; do
        wait "$pid" || { echo "training failed: see $out/train_pose_*.log" >&2; exit 1; }
    done
    echo "networks up to $((k + 2)) trained after $(( $(date +%s) - started )) s" >&2
done

"$boombox" evaluate --run "${runs[@]}" --data "$data" --split test --no-progress \
    --json models/metrics.json --plot models/reliability.png | tee "$out/evaluate.txt"
"$boombox" export --run "${runs[@]}" --out models/boombox_pose.onnx
echo "make models took $(( $(date +%s) - started )) s ($members networks x $epochs epochs, $days days)" | tee -a "$out/evaluate.txt"
