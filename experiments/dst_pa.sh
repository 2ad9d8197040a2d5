#!/usr/bin/env bash
# Every long-run result of Chapter 5 (MOIQ-PA, Algorithm 2) on continuous DST, from the experts of Chapter 4:
#   100 more demonstrations per expert (for the 1 % regime), then MOIQ-PA in the low-annotation regime with
#   full-trajectory and 10-step windows, with Table 4's wrong labels, at 1 %, and on imbalanced data sets;
#   then NMI/ENT of the low-annotation networks' mean action (they are saved in data/dst/).
# Needs data/dst/ (run experiments/dst.sh first, or use the committed files). Writes results/dst_pa/.
# Resumable: a finished results file is skipped, a killed training resumes from runs/dst_pa/.
# JOBS=2 runs two trainings side by side (one thread each). Usage: bash experiments/dst_pa.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
JOBS=${JOBS:-2}
R=results/dst_pa D=data/dst RUNS=runs/dst_pa
mkdir -p "$R" "$RUNS"
CLI="$PY -m moirl_lite"

[ -f "$D/demos_100.npz" ] || $CLI collect --experts "$D"/expert_0.pt "$D"/expert_1.pt "$D"/expert_2.pt \
  --episodes 100 --seed 1 --out "$D/demos_100.npz" --results "$R/demos_100.json"

: > "$RUNS/queue.txt"
add() {  # name demos extra-flags...
  local name=$1 demos=$2; shift 2
  [ -f "$R/$name.json" ] || echo "$CLI train --algo moiq_pa --config configs/dst/moiq_pa.json --demos $demos $* \
--disentangle 100 --keep-paths --no-sweep --no-progress --run-dir $RUNS/$name --results $R/$name.json" >> "$RUNS/queue.txt"
}
for seed in 0 1 2 3 4; do  # low annotation first (Tables 1 and 2 average 5 seeds), then wrong labels (Table 4: 3)
  add "low_full_seed$seed" "$D/demos.npz" --regime low --seed $seed --actor-out "$D/moiq_pa_low_seed$seed.pt"
done
for seed in 0 1 2; do
  add "noisy_full_seed$seed" "$D/demos.npz" --regime noisy --seed $seed
done
for seed in 0 1; do
  add "low_w10_seed$seed" "$D/demos.npz" --regime low --window 10 --seed $seed
done
add "onepct_full_seed0" "$D/demos_100.npz" --regime one-percent --seed 0
add "imb_1_5_10_seed0" "$D/demos.npz" --regime imbalanced:1,5,10 --seed 0
xargs -P "$JOBS" -I{} bash -c '{}' < "$RUNS/queue.txt"

# Table 1 again, from each saved low-annotation network's mean action (the policy its returns describe)
mkdir -p "$R/mean_action"
for seed in 0 1 2 3 4; do
  out="$R/mean_action/low_full_seed$seed.json"
  [ -f "$out" ] || $CLI disentangle --actor "$D/moiq_pa_low_seed$seed.pt" --demos "$D/demos.npz" --episodes 100 \
    --policy mean --results "$out"
done
echo "done: $(ls "$R" | wc -l) results files in $R"
