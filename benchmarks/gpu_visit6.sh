#!/usr/bin/env bash
# GPU visit 6 (issue 9): the Design Pareto front over training at GPU scale, in two parts that
# fit the 600 s command limit when given one command each (the machine keeps /tmp while warm).
#   PARTS=train: the equal-budget run of ROBOT (default cheetah) for each arch of ARCHS (default
#     "mlp mdh"), one after the other so each has the card to itself (its wall-clock is the
#     figure's axis), keeping a checkpoint every KEEP iterations.
#   PARTS=search: benchmarks/front_over_training.py on each run, the runs side by side, with
#     SEARCH_ARGS (default: pareto's defaults) and SEARCH_S seconds; rerun it to go on where a
#     timeout stopped it (finished checkpoints are cached). Side by side is no faster in total
#     than one after the other (on an H100, 10 searches in 475 s, each at about half its lone
#     speed), but one command then finishes every run. Then the figure of all runs, and one archive per
#     run: history, config, front_over_training.json and figure, logs, no checkpoints.
# The seventh session ran PARTS=train (392 s with the stack's install, H100) and then
# PARTS=search SEARCH_S=520 (493 s) for the cheetah, KEEP=12: 5 checkpoints per run.
. "$(dirname "$0")/gpu_lib.sh"
robot=${ROBOT:-cheetah}
archs=${ARCHS:-mlp mdh}
run_dir() { echo /tmp/series_${robot}_$1; }
for part in ${PARTS:-train search}; do
  if [ $part = train ]; then
    for arch in $archs; do
      RUN=$(run_dir $arch)
      ( time timeout -s TERM ${TRAIN_S:-345} python -m mocha_torch train $robot --arch $arch --run-dir $RUN \
        --steps ${BUDGET:-3e7} --tf32 true --progress false --eval-every 5 --checkpoint-every 1000 \
        --keep-checkpoints ${KEEP:-12} ) 2>&1 | quiet > $RUN.train.log
      tail -5 $RUN.train.log
    done
  else
    pids=() labels=()
    for arch in $archs; do
      RUN=$(run_dir $arch)
      ( time timeout -s TERM ${SEARCH_S:-400} python benchmarks/front_over_training.py $arch=$RUN \
        -o $RUN/front_over_training.png $SEARCH_ARGS ) 2>&1 | quiet >> $RUN.search.log &
      pids+=($!) labels+=($arch=$RUN)
    done
    finished=1
    for pid in ${pids[@]}; do wait $pid || finished=0; done
    tail -n 4 $(for arch in $archs; do echo $(run_dir $arch).search.log; done)
    if [ $finished = 1 ]; then  # every checkpoint is cached now: this only draws
      python benchmarks/front_over_training.py ${labels[@]} -o $OUT/${robot}_front_over_training.png \
        $SEARCH_ARGS 2>&1 | quiet | tail -3
    else
      echo "a search stopped before its last checkpoint: run PARTS=search again"
    fi
    for arch in $archs; do
      RUN=$(run_dir $arch)
      cp $RUN.train.log $RUN.search.log $RUN/
      keep $RUN $OUT/series_${robot}_${arch}.tar.gz
    done
  fi
done
