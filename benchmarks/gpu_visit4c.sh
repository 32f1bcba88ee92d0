#!/usr/bin/env bash
# GPU visit 4, part 3 (issue 9): MDH and MDMLP on cheetah and walker at one equal env-step
# budget (BUDGET), TF32 matmuls for all four, each searched with the same search budget.
# Needs moocore's wheels: benchmarks/gpu_stage_extra.sh here, then on the machine
#   python -m pip install -q --no-deps --target /tmp/site .devstack/c/*.whl
. "$(dirname "$0")/gpu_lib.sh"
for robot in ${ROBOTS:-cheetah walker}; do
  for arch in mdh mlp; do
    RUN=/tmp/cmp_${robot}_${arch}
    timeout -s TERM ${TRAIN_S:-200} python -m mocha_torch train $robot --arch $arch --run-dir $RUN \
      --steps ${BUDGET:-2e7} --tf32 true --progress false --eval-every 10 --checkpoint-every 1000 2>&1 | quiet \
      > $OUT/train_${robot}_${arch}.log
    ( time timeout 90 python -m mocha_torch pareto $RUN --seeds 0 --generations 10 ) 2>&1 | quiet \
      > $OUT/pareto_${robot}_${arch}.log
    ( time timeout 60 python -m mocha_torch generalist $RUN --budget 48 ) 2>&1 | quiet > $OUT/generalist_${robot}_${arch}.log
    tar czf $OUT/cmp_${robot}_${arch}.tar.gz -C $RUN --exclude='checkpoint*.pt' .
    tail -1 $OUT/train_${robot}_${arch}.log; grep -E "hypervolume|real" $OUT/pareto_${robot}_${arch}.log | tail -2
  done
done
