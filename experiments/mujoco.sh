#!/usr/bin/env bash
# Chapter 6's learners on the demonstrations of experiments/mujoco_experts.sh (run that first):
#   MOIQ (beta = 5 and 0), MOIQ-PA in the low-annotation regime, IQ-Learn per preference and BC,
#   for each environment in ENVS and each seed in SEEDS; ALGOS picks a subset (default: all five);
#   ALGOS=moiq_rawobs adds the ablation of Chapter 6.3 (raw observations, 60k steps);
#   ALGOS=moiq_actor_lr: MOIQ (beta = 5) with actor learning rate 3e-4 instead of 3e-5, one change at a time
#   (the diagnosis of the locomotion issue; results/mujoco/<env>/ablation/); ALGOS=moiq_value_loss: the 'value'
#   IQ-Learn loss instead of the task's (Hopper and Walker use 'v0').
#   ALGOS=moiq_300k continues each seed's finished 100k MOIQ run (beta = 5) to 300k steps, in its own run
#   directory and results file (the budget check of Chapter 6.4; run ALGOS=moiq first).
# Budget (configs/mujoco/*.json): 100k environment steps per run, 128x128 networks; IQ-Learn gets 100k per
# preference (n times MOIQ's interactions, as in the paper; IQ-Learn's own HalfCheetah budget is 500k).
# With raw observations 100k steps were too few on Mo-HalfCheetah (results/mujoco/halfcheetah/raw_obs/);
# with standardized ones ("obs_norm": "demos") MOIQ runs on every preference by then.
# About 20 to 30 min per MOIQ run (IQ-Learn: 12 to 17 min per preference) on one core here, two side by side. A finished shorter run is continued, not restarted.
# Writes results/mujoco/<env>/ (one JSON per run, with provenance) and the best MOIQ actors to data/mujoco/<env>/.
# Resumable: a run whose results file exists is skipped, and a killed training resumes from runs/mujoco/.
# DRY=1 prints the command lines instead. Usage: ENVS=halfcheetah SEEDS="0 1 2" ALGOS="moiq" JOBS=2 bash experiments/mujoco.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
JOBS=${JOBS:-2}
ENVS=${ENVS:-"halfcheetah walker hopper"}
SEEDS=${SEEDS:-"0 1 2"}
ALGOS=${ALGOS:-"moiq moiq_beta0 moiq_pa iq bc"}
CLI="$PY -m moirl_lite"
declare -A ENV_ID=([halfcheetah]=mo-halfcheetah-v5 [hopper]=mo-hopper-v5 [walker]=moirl_lite/MoWalker-v0)
declare -A PREFS=([halfcheetah]="0.9,0.1;0.5,0.5;0.1,0.9" [walker]="0.9,0.1;0.5,0.5;0.1,0.9"
                  [hopper]="0.8,0.1,0.1;0.1,0.8,0.1;0.1,0.1,0.8")
declare -A LOSS=([halfcheetah]=value [walker]=v0 [hopper]=v0)  # IQ-Learn's choice per task

mkdir -p runs/mujoco
jobs=runs/mujoco/learners${DRY:+.dry}.txt  # a dry run must not truncate the list a live run is reading
: > "$jobs"
for env in $ENVS; do
  D=data/mujoco/$env R=results/mujoco/$env RUNS=runs/mujoco/$env
  mkdir -p "$R"
  common="--env-id ${ENV_ID[$env]} --iq-loss ${LOSS[$env]} --demos $D/demos.npz --no-progress"
  for seed in $SEEDS; do
    add() {  # name, then the rest of the command line; $pre, if set, runs first in the same job
      local name=$1; shift
      [ -f "$R/$name.json" ] || echo "${pre:-}$CLI train $common $* --seed $seed --run-dir $RUNS/$name --results $R/$name.json" >> "$jobs"  # a job's own flags win
    }
    for algo in $ALGOS; do
      case $algo in
        moiq) add moiq_beta5_seed$seed --algo moiq --config configs/mujoco/moiq.json --beta 5 \
                --preferences "'${PREFS[$env]}'" --actor-out "$D/moiq_beta5_seed$seed.pt" ;;
        moiq_rawobs) add moiq_rawobs_seed$seed --algo moiq --config configs/mujoco/moiq.json --beta 5 --obs-norm box \
                --steps 60000 --preferences "'${PREFS[$env]}'" --no-sweep ;;  # the ablation of Chapter 6.3
        moiq_300k) long=moiq_beta5_300k_seed$seed  # starts from a copy of the 100k run's final checkpoint
            pre="mkdir -p $RUNS/$long && { [ -f $RUNS/$long/checkpoint.pt ] || cp $RUNS/moiq_beta5_seed$seed/checkpoint.pt $RUNS/$long/; } && " \
              add $long --algo moiq --config configs/mujoco/moiq.json --beta 5 --steps 300000 --preferences "'${PREFS[$env]}'" ;;
        moiq_beta0) add moiq_beta0_seed$seed --algo moiq --config configs/mujoco/moiq.json --beta 0 \
                --preferences "'${PREFS[$env]}'" ;;
        moiq_pa) add moiq_pa_low_seed$seed --algo moiq_pa --config configs/mujoco/moiq_pa.json --regime low \
                --preferences "'${PREFS[$env]}'" --disentangle 100 ;;
        iq) j=0
            IFS=';' read -ra each <<< "${PREFS[$env]}"
            for w in "${each[@]}"; do
              add iq_pref${j}_seed$seed --algo iq --config configs/mujoco/iq.json --preferences "$w" --no-sweep
              j=$((j + 1))
            done ;;
        bc) add bc_seed$seed --algo bc --config configs/mujoco/bc.json --preferences "'${PREFS[$env]}'" ;;
        moiq_actor_lr) mkdir -p "$R/ablation"  # the locomotion diagnosis: the paper's actor learning rate, 10x ours
            add ablation/moiq_beta5_actor_lr3e-4_seed$seed --algo moiq --config configs/mujoco/moiq.json --beta 5 \
                --actor-lr 3e-4 --preferences "'${PREFS[$env]}'" --no-sweep ;;
        moiq_value_loss) mkdir -p "$R/ablation"  # the other IQ-Learn variant ('value' where the task uses 'v0')
            add ablation/moiq_beta5_value_loss_seed$seed --algo moiq --config configs/mujoco/moiq.json --beta 5 \
                --preferences "'${PREFS[$env]}'" --no-sweep --iq-loss value ;;
      esac
    done
  done
done
[ -n "${DRY:-}" ] && { cat "$jobs"; exit 0; }  # DRY=1: print the command lines only
xargs -d '\n' -P "$JOBS" -I{} bash -c '{}' < "$jobs"  # -d: keep each line's quotes for bash
echo "done: $(cat "$jobs" | wc -l) runs"
