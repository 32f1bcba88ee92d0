#!/usr/bin/env bash
# GPU visit 6 (issue 9): the Design Pareto front over training at GPU scale. The equal-budget
# run of ROBOT (default cheetah) for each arch of ARCHS (default "mdh"; the MDMLP's training
# alone takes about 330 s, so run ARCHS=mlp as a command of its own), keeping a checkpoint
# every KEEP iterations, then benchmarks/front_over_training.py searches each kept checkpoint
# on this machine (SEARCH_ARGS, default: pareto's defaults). Brings back one archive per run:
# history, config, front_over_training.json and its figure, no checkpoints.
. "$(dirname "$0")/gpu_lib.sh"
robot=${ROBOT:-cheetah}
for arch in ${ARCHS:-mdh}; do
  RUN=/tmp/series_${robot}_${arch}
  ( time timeout -s TERM ${TRAIN_S:-340} python -m mocha_torch train $robot --arch $arch --run-dir $RUN \
    --steps ${BUDGET:-3e7} --tf32 true --progress false --eval-every 5 --checkpoint-every 1000 \
    --keep-checkpoints ${KEEP:-10} ) 2>&1 | quiet > $RUN.train.log
  ( time timeout -s TERM ${SEARCH_S:-400} python benchmarks/front_over_training.py $arch=$RUN \
    -o $RUN/front_over_training.png $SEARCH_ARGS ) 2>&1 | quiet | tee $RUN.search.log
  cp $RUN.train.log $RUN.search.log $RUN/
  keep $RUN $OUT/series_${robot}_${arch}.tar.gz
done
