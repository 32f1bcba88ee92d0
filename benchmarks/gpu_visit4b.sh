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
# Rollouts for videos (rendered later, anywhere): each objective's best front entry, the generalist.
mkdir -p $OUT/trajectories
for o in $(python -c "import json; print(*json.load(open('$RUN/pareto/front.json'))['objectives'])"); do
  i=$(python -c "import json; f=json.load(open('$RUN/pareto/front.json'))['front']; \
print(max(range(len(f)), key=lambda i: f[i]['return_$o']))")
  timeout 60 python -m mocha_torch render $RUN --from-set $RUN/pareto/front.json --index $i \
    --save-trajectory $OUT/trajectories/$o.npz --no-video 2>&1 | quiet | tail -1
done
timeout 60 python -m mocha_torch render $RUN --from-set $RUN/generalist/generalist.json --index 0 \
  --tradeoff 0.3333,0.3333,0.3334 --save-trajectory $OUT/trajectories/generalist.npz --no-video 2>&1 | quiet | tail -1
STEPS=$(python -c "import json; print(json.loads(open('$RUN/history.jsonl').readlines()[-1])['env_steps'])")
timeout -s TERM ${TF32_S:-150} python -m mocha_torch train cheetah --run-dir /tmp/gpurun_tf32 --steps $STEPS --tf32 true \
  --progress false --eval-every 40 --checkpoint-every 100 2>&1 | quiet | tee $OUT/train_tf32.log | tail -2
tar czf $OUT/gpurun_tf32.tar.gz -C /tmp/gpurun_tf32 --exclude='checkpoint*.pt' .
