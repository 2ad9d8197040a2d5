#!/usr/bin/env bash
# Replay records of every shipped MuJoCo network (moirl_lite.replay; Chapter 6, "Replays on another machine"):
#   each expert from the reset seeds of its demonstrations (collect --seed 0: expert i from 1000 i),
#   each shipped MOIQ network from the held-out test seeds (moirl_lite.experiment.TEST_SEED = 30 000),
#   10 mean-action episodes per preference, with the digests of the weights and of the actions.
# Writes results/mujoco/<task>/replay/<network>.json, whose provenance names the numerics mode, the CPU and
# torch's vector ISA. About 2 minutes on one core. A record whose file exists is kept: delete it to re-record.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
for D in data/mujoco/*/; do
  task=$(basename "$D") R=results/mujoco/$(basename "$D")/replay
  mkdir -p "$R"
  for i in 0 1 2; do
    [ -f "$R/expert_$i.json" ] || $PY -m moirl_lite replay --actor "${D}expert_$i.pt" --seed $((1000 * i)) \
      --episodes 10 --results "$R/expert_$i.json"
  done
  for net in "$D"moiq_*.pt; do
    name=$(basename "$net" .pt)
    [ -f "$R/$name.json" ] || $PY -m moirl_lite replay --actor "$net" --seed 30000 --episodes 10 \
      --results "$R/$name.json"
  done
done
