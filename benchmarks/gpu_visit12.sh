#!/usr/bin/env bash
# GPU visit 12 (issue 5): what the twelfth session left open with the `gpu-fast` preset. PARTS, in order:
#   walker: the walker's table with this code, (a) to (d), the compiled path, every flag but bf16
#           (the walker's gpu-fast) and every flag (throughput.py --variants compiled,nobf16,collect_compile);
#   seeds:  the walker's learning check of its gpu-fast (gpu_visit11.sh's walker part, mode nobf16, SEEDS
#           default "0 1", 3e7 steps, each run searched; compare with docs/results/e2e12_h100);
#   budget: the paper's budget, 3e9 cheetah steps with --preset gpu-fast, quick evaluation every 500
#           iterations; SIGTERM at BUDGET_S (default 570 s) checkpoints it, and calling the part
#           again on the same warm machine resumes it; budget.tar.gz holds the run without checkpoints;
#   table:  the cheetah's table (a) to (d), compiled and every flag (on an H200: the H200 table).
. "$(dirname "$0")/gpu_lib.sh"
here=$(dirname "$0")
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
table() {  # ROBOT VARIANTS: gpu_visit7.sh's bench with the env stages too
  ROBOT=$1 VARIANTS=$2 PARTS=bench ARCHS=mdh STAGES=env,train TAG=table12 BENCH_S=${BENCH_S:-400} \
    bash $here/gpu_visit7.sh | tail -4; }
for part in ${PARTS:-walker seeds}; do
  case $part in
    walker) table walker compiled,nobf16,collect_compile ;;
    seeds) PARTS=walker E2E_MODES=nobf16 SEEDS="${SEEDS:-0 1}" bash $here/gpu_visit11.sh ;;
    budget) run=/tmp/budget_cheetah
            new="--preset gpu-fast --run-dir $run --eval-every 500 --checkpoint-every 500"  # a resumed run keeps them
            if [ -f $run/checkpoint.pt ]; then new="--resume $run"; fi
            timeout -s TERM ${BUDGET_S:-570} python -m mocha_torch train cheetah $new --steps 3e9 --progress false \
              2>&1 | quiet | tee -a $OUT/budget.log | tail -3
            keep $run $OUT/budget.tar.gz ;;
    table) table cheetah compiled,collect_compile ;;
  esac
done
