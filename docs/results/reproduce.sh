#!/usr/bin/env bash
# Makes the results page (`make results`): simulates box 0 (20 days of 315 drops) and eleven other boxes
# (box 9: 4 days, boxes 1-8: 2 days, box 10: 1 day), runs `boombox experiment` on box 0 (three seeds,
# both splits, the variants on the held-out day, the ablations) and `boombox transfer` on the other
# boxes side by side (one torch thread each), then the data-scale experiment on 30 days of box 0, and
# writes docs/results/README.md with `boombox report`.
# Finished runs are reused, so an interrupted run goes on where it stopped. It needs about 45 GB of
# disk under OUT_DIR (the 71 simulated days about 17 GB, the data sets built from them the rest) and,
# on two cores, about 4 h (most of it the experiment's 30 runs and the data-scale experiment's 6; the
# seeds may run as separate processes side by side, each with its own --seeds or --variant-seeds, and
# a last pass reuses them).
#   usage: docs/results/reproduce.sh [OUT_DIR (out/results)] [EPOCHS (10)]
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-out/results}
epochs=${2:-10}
boombox=${BOOMBOX:-.venv/bin/boombox}
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
started=$(date +%s)
mkdir -p "$out"
dataset() { "$boombox" dataset "$@" --out "$out/cache" --quiet | sed -n 's/^data set: //p'; }

box0=$(dataset --simulate 20 --seed 0 --drops 315)
echo "box 0: $box0 ($(( $(date +%s) - started )) s)" >&2
"$boombox" experiment --data "$box0" --out "$out/experiment" --seeds 0 1 2 --splits day random --epochs "$epochs" --threads 1 \
    --variants binarised "no mirror" "shape cube" "shape small_cuboid" "shape large_cuboid" "train 1575" "train 3150" \
    --variant-splits day --no-progress > "$out/experiment.log" 2>&1 &
experiment=$!

box9=$(dataset --simulate 4 --seed 9 --drops 315)
for seed in 1 2 3 4 5 6 7 8; do dataset --simulate 2 --seed "$seed" --drops 315 > /dev/null; done
dataset --simulate 1 --seed 10 --drops 315 > /dev/null
sessions=()
for seed in 1 2 3 4 5 6 7 8 9 10; do sessions+=("$out"/cache/sim/box_"$seed"_315/session_*.mcap); done
boxes=$("$boombox" dataset "${sessions[@]}" --out "$out/cache" --quiet | sed -n 's/^data set: //p')
echo "boxes 1-10: $boxes ($(( $(date +%s) - started )) s)" >&2
# The box-0 model the transfer scores: the first seed's held-out-day network (trained by the experiment).
box0_run="$out/experiment/day/pose_network/seed_0"
until [[ -f "$box0_run/evaluation.json" ]] || ! kill -0 "$experiment" 2>/dev/null; do sleep 30; done
"$boombox" transfer --boxes-data "$boxes" --test-boxes 9 10 --new-box-data "$box9" --new-box-test session_003 \
    --box0-run "$box0_run" --out "$out/transfer" --seeds 0 1 2 --epochs "$epochs" --threads 1 --no-progress \
    > "$out/transfer.log" 2>&1
wait "$experiment" || { echo "boombox experiment failed: see $out/experiment.log" >&2; exit 1; }
# The data-scale curve beyond the 20 days: 30 days of box 0 (the first 20 the same simulated days),
# holding out the same day per seed, so every point is scored on the same test drops.
box0_30=$(dataset --simulate 30 --seed 0 --drops 315)
echo "box 0, 30 days: $box0_30 ($(( $(date +%s) - started )) s)" >&2
"$boombox" experiment --data "$box0_30" --out "$out/scale" --seeds 0 1 2 --splits day --epochs "$epochs" --threads 1 \
    --held-out-days session_019 session_018 session_017 --variants "train 6300" --no-ablations --no-progress \
    > "$out/scale.log" 2>&1
"$boombox" report --experiment "$out/experiment" --transfer "$out/transfer" --scale "$out/scale" --out docs/results
echo "make results took $(( $(date +%s) - started )) s" >&2
