#!/usr/bin/env bash
# GPU visit 4, part 2 (issues 3, 4, 5): a real cheetah MDH run at the gpu preset, both searches
# on it, timed, rollout trajectories of chosen designs for videos, and a TF32 run of the same
# length as a learning check. Results land in $OUT as each step ends.
# Set-up on the shared machines (moocore needs .devstack/c): docs/performance.md.
. "$(dirname "$0")/gpu_lib.sh"
RUN=/tmp/gpurun
timeout -s TERM ${TRAIN_S:-150} python -m mocha_torch train cheetah --run-dir $RUN --steps 3e9 --progress false \
  --eval-every 40 --checkpoint-every 100 2>&1 | quiet | tee $OUT/train.log | tail -3
tar czf $OUT/gpurun_train.tar.gz -C $RUN --exclude='checkpoint*.pt' .
( time timeout ${PARETO_S:-200} python -m mocha_torch pareto $RUN --seeds 0 1 2 ) 2>&1 | quiet > $OUT/pareto.log \
  || ( time timeout 90 python -m mocha_torch pareto $RUN --seeds 0 --generations 10 ) 2>&1 | quiet >> $OUT/pareto.log
tail -3 $OUT/pareto.log
( time timeout ${GENERALIST_S:-120} python -m mocha_torch generalist $RUN ) 2>&1 | quiet > $OUT/generalist.log
tail -3 $OUT/generalist.log
tar czf $OUT/gpurun_search.tar.gz -C $RUN pareto generalist
front_trajectories $RUN $OUT/trajectories 0.3333,0.3333,0.3334
STEPS=$(python -c "import json; print(json.loads(open('$RUN/history.jsonl').readlines()[-1])['env_steps'])")
timeout -s TERM ${TF32_S:-150} python -m mocha_torch train cheetah --run-dir /tmp/gpurun_tf32 --steps $STEPS --tf32 true \
  --progress false --eval-every 40 --checkpoint-every 100 2>&1 | quiet | tee $OUT/train_tf32.log | tail -2
tar czf $OUT/gpurun_tf32.tar.gz -C /tmp/gpurun_tf32 --exclude='checkpoint*.pt' .
