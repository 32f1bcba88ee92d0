#!/usr/bin/env bash
# GPU visit 4, part 3 (issue 9): MDH and MDMLP on cheetah and walker at one equal env-step
# budget (BUDGET), TF32 matmuls for all four, each searched with the same search budget
# (pareto and generalist at their defaults, one search seed; PARETO_ARGS, GENERALIST_ARGS
# change that). ROBOTS and ARCHS pick the runs,
# so that the four fit into separate 10-minute commands; the walker MDH also saves rollouts
# for videos. Needs moocore's wheels: benchmarks/gpu_stage_extra.sh here, then on the machine
#   python -m pip install -q --no-deps --target /tmp/site .devstack/c/*.whl
. "$(dirname "$0")/gpu_lib.sh"
for robot in ${ROBOTS:-cheetah walker}; do
  for arch in ${ARCHS:-mdh mlp}; do
    RUN=/tmp/cmp_${robot}_${arch}
    ( time timeout -s TERM ${TRAIN_S:-400} python -m mocha_torch train $robot --arch $arch --run-dir $RUN \
      --steps ${BUDGET:-3e7} --tf32 true --progress false --eval-every 5 --checkpoint-every 1000 ) 2>&1 | quiet \
      > $OUT/train_${robot}_${arch}.log
    keep $RUN $OUT/cmp_${robot}_${arch}.tar.gz  # what is done so far comes back if the command is cut off
    ( time timeout ${PARETO_S:-200} python -m mocha_torch pareto $RUN ${PARETO_ARGS:---seeds 0} ) 2>&1 | quiet \
      > $OUT/pareto_${robot}_${arch}.log
    keep $RUN $OUT/cmp_${robot}_${arch}.tar.gz
    ( time timeout ${GENERALIST_S:-120} python -m mocha_torch generalist $RUN $GENERALIST_ARGS ) 2>&1 | quiet \
      > $OUT/generalist_${robot}_${arch}.log
    if [ $robot = walker ] && [ $arch = mdh ]; then front_trajectories $RUN $RUN/trajectories 0.5,0.5; fi
    keep $RUN $OUT/cmp_${robot}_${arch}.tar.gz
    echo "== $robot $arch"; grep -E "real" $OUT/train_${robot}_${arch}.log
    grep -E "hypervolume|real" $OUT/pareto_${robot}_${arch}.log | tail -2
  done
done
