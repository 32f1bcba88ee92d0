#!/usr/bin/env bash
# GPU visit 11 (issue 5): the base networks' bias after the product (`functional.linear`)
# instead of in `baddbmm`. PARTS, in this order:
#   layout:  one minibatch step's network work, three arithmetics of the generated networks (LAYOUTS)
#            (benchmarks/base_network_layout.py, bf16; FP32=1 float32 too);
#   ab:      gpu_visit10.sh's: the cheetah MDH's training stages with this code and with the code before it
#            (OLD, default .devstack/old, made by `git archive 0c87f64 mocha_torch envs | tar -x -C .devstack/old`),
#            one process each, same machine: throughput.py --variants AB_VARIANTS (default compiled,collect_compile);
#   profile: gpu_visit10.sh's (the iteration with every flag, its kernel summary: profile_collect.*);
#   walker:  the walker's learning check of every flag against the compiled path
#            (gpu_visit5a.sh's e2e, E2E_MODES default "collect compiled", SEEDS default 1,
#            3e7 steps, each run searched; TRAIN_S default 240 s: on a fresh machine the first
#            walker run spent 83 s compiling its first iteration, and 120 s cut it at iteration 20).
. "$(dirname "$0")/gpu_lib.sh"
here=$(dirname "$0")
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
layout() { (cd benchmarks && timeout ${LAYOUT_S:-300} python base_network_layout.py $1 --variants ${LAYOUTS:-out_in,bias_after,bias_after_pad} --json $OUT/layout_$2.json) \
             2>&1 | quiet | grep -v -E "UserWarning|_warn_once" | tee $OUT/layout_$2.log; }
for part in ${PARTS:-layout ab}; do
  case $part in
    layout) layout "" bf16; if [ "${FP32:-0}" = 1 ]; then layout --fp32 fp32; fi ;;
    ab) PARTS=ab AB_NEW=${AB_VARIANTS:-compiled,collect_compile} AB_OLD=${AB_VARIANTS:-compiled,collect_compile} \
          AB_TAG=ab11 bash $here/gpu_visit10.sh ;;
    profile) PARTS=profile bash $here/gpu_visit10.sh | tail -30 ;;
    walker) TRAIN_S=${TRAIN_S:-240} PARTS=e2e E2E_ROBOT=walker E2E_MODES="${E2E_MODES:-collect compiled}" SEEDS="${SEEDS:-1}" E2E_STEPS=3e7 \
              PARETO=1 bash $here/gpu_visit5a.sh | tail -${TAIL:-12} ;;
  esac
done
