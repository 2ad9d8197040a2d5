#!/usr/bin/env bash
# Chapter 6's experts and demonstrations, from scratch, on a CPU:
#   one SAC expert per preference -> 10 demonstrations per expert (its mean action), for each task in ENVS.
#   HalfCheetah: configs/mujoco/expert.json (100k environment steps, 256x256, the last network).
#   Tasks that can fall (Hopper, Walker, Ant, Humanoid): configs/mujoco/expert_legged.json (300k steps) and
#   --keep-best, the network of the best periodic evaluation (3 episodes each): SAC's last one often falls.
#   150k was too few on Mo-Hopper: the best network for [0.8, 0.1, 0.1] stood still (x-velocity ~0) and later ones fell.
# Writes data/mujoco/<env>/ (expert_<i>.pt, demos.npz) and results/mujoco/<env>/ (one JSON per step, with provenance).
# Resumable: a step whose output exists is skipped, and a killed training resumes from runs/mujoco/.
# JOBS=2 trains two experts side by side (one thread each); a 100k-step expert is ~25 min on this machine.
# DRY=1 prints the expert command lines. Usage: ENVS="halfcheetah hopper walker" bash experiments/mujoco_experts.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
JOBS=${JOBS:-2}
ENVS=${ENVS:-"halfcheetah hopper walker"}
CLI="$PY -m moirl_lite"
declare -A ENV_ID=([halfcheetah]=mo-halfcheetah-v5 [hopper]=mo-hopper-v5 [walker]=moirl_lite/MoWalker-v0
                   [ant]=moirl_lite/MoAnt-v0 [humanoid]=moirl_lite/MoHumanoid-v0)
declare -A PREFS=([halfcheetah]="0.9,0.1 0.5,0.5 0.1,0.9" [walker]="0.9,0.1 0.5,0.5 0.1,0.9"
                  [ant]="0.9,0.1 0.5,0.5 0.1,0.9" [hopper]="0.8,0.1,0.1 0.1,0.8,0.1 0.1,0.1,0.8"
                  [humanoid]="0.6,0.1,0.1,0.1,0.1 0.1,0.6,0.1,0.1,0.1 0.1,0.1,0.6,0.1,0.1 0.1,0.1,0.1,0.6,0.1 0.1,0.1,0.1,0.1,0.6")

declare -A EXPERT=([halfcheetah]="--config configs/mujoco/expert.json"
                   [hopper]="--config configs/mujoco/expert_legged.json --keep-best"
                   [walker]="--config configs/mujoco/expert_legged.json --keep-best"
                   [ant]="--config configs/mujoco/expert_legged.json --keep-best"
                   [humanoid]="--config configs/mujoco/expert_legged.json --keep-best")

mkdir -p runs/mujoco
jobs=runs/mujoco/experts${DRY:+.dry}.txt  # a dry run must not truncate the list a live run is reading
: > "$jobs"
for env in $ENVS; do
  D=data/mujoco/$env R=results/mujoco/$env
  mkdir -p "$D" "$R"
  i=0
  for pref in ${PREFS[$env]}; do
    [ -f "$D/expert_$i.pt" ] || echo "$CLI train-expert ${EXPERT[$env]} --env-id ${ENV_ID[$env]} \
--preference $pref --seed $i --no-progress --run-dir runs/mujoco/$env/expert_$i --out $D/expert_$i.pt \
--results $R/expert_$i.json" >> "$jobs"
    i=$((i + 1))
  done
done
[ -n "${DRY:-}" ] && { cat "$jobs"; exit 0; }  # DRY=1: print the command lines only
xargs -d '\n' -P "$JOBS" -I{} bash -c '{}' < "$jobs"

for env in $ENVS; do
  D=data/mujoco/$env R=results/mujoco/$env
  [ -f "$D/demos.npz" ] || $CLI collect --experts $(ls "$D"/expert_*.pt | sort) --episodes 10 --seed 0 --deterministic \
    --out "$D/demos.npz" --results "$R/demos.json"
done
