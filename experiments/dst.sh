#!/usr/bin/env bash
# Every long-run result of Chapter 4, from scratch, on a CPU:
#   3 SAC experts -> 10 demonstrations each -> MOIQ (beta = 5 and 0), IQ-Learn per preference, BC; 3 seeds
#   (5 for MOIQ with beta = 5).
# Writes data/dst/ (experts, demonstrations) and results/dst/ (one JSON per run, with provenance).
# Resumable: a step whose output exists is skipped, and a killed training resumes from runs/dst/.
# JOBS=2 runs two trainings side by side (one thread each). Usage: bash experiments/dst.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
JOBS=${JOBS:-2}
R=results/dst D=data/dst RUNS=runs/dst
mkdir -p "$R" "$D" "$RUNS"
PREFS=("0.9,0.1" "0.5,0.5" "0.1,0.9")
CLI="$PY -m moirl_lite"

queue() {  # run the queued command lines, JOBS at a time; stop on the first failure
  xargs -P "$JOBS" -I{} bash -c '{}' < "$1"
}

: > "$RUNS/experts.txt"
for i in 0 1 2; do
  [ -f "$D/expert_$i.pt" ] && continue
  echo "$CLI train-expert --config configs/dst/expert.json --preference ${PREFS[$i]} --seed $i --no-progress \
--run-dir $RUNS/expert_$i --out $D/expert_$i.pt --results $R/expert_$i.json" >> "$RUNS/experts.txt"
done
queue "$RUNS/experts.txt"

[ -f "$D/demos.npz" ] || $CLI collect --experts "$D"/expert_0.pt "$D"/expert_1.pt "$D"/expert_2.pt \
  --episodes 10 --seed 0 --out "$D/demos.npz" --results "$R/demos.json"

: > "$RUNS/learners.txt"
for seed in 0 1 2; do
  for beta in 5 0; do
    out=$R/moiq_beta${beta}_seed$seed
    [ -f "$out.json" ] || echo "$CLI train --algo moiq --config configs/dst/moiq.json --beta $beta --seed $seed \
--demos $D/demos.npz --keep-paths --no-progress --run-dir $RUNS/moiq_beta${beta}_seed$seed --results $out.json" >> "$RUNS/learners.txt"
  done
  for j in 0 1 2; do
    out=$R/iq_pref${j}_seed$seed
    [ -f "$out.json" ] || echo "$CLI train --algo iq --config configs/dst/iq.json --preferences ${PREFS[$j]} --seed $seed \
--demos $D/demos.npz --keep-paths --no-sweep --no-progress --run-dir $RUNS/iq_pref${j}_seed$seed --results $out.json" >> "$RUNS/learners.txt"
  done
  out=$R/bc_seed$seed
  [ -f "$out.json" ] || echo "$CLI train --algo bc --config configs/dst/bc.json --seed $seed --demos $D/demos.npz \
--keep-paths --no-progress --run-dir $RUNS/bc_seed$seed --results $out.json" >> "$RUNS/learners.txt"
done
for seed in 3 4; do  # MOIQ (beta = 5) gets two more seeds: without the absorbing state, these two failed
  out=$R/moiq_beta5_seed$seed
  [ -f "$out.json" ] || echo "$CLI train --algo moiq --config configs/dst/moiq.json --beta 5 --seed $seed \
--demos $D/demos.npz --keep-paths --no-progress --run-dir $RUNS/moiq_beta5_seed$seed --results $out.json" >> "$RUNS/learners.txt"
done
queue "$RUNS/learners.txt"
echo "done: $(ls "$R" | wc -l) results files in $R"
