#!/usr/bin/env bash
# GPU visit 12 (issue 5): what the twelfth session left open with the `gpu-fast` preset. PARTS, in order:
#   walker: the walker's table with this code, (a) to (d), the compiled path, every flag but bf16
#           (the walker's gpu-fast) and every flag (throughput.py --variants compiled,nobf16,collect_compile);
#   seeds:  the walker's learning check of its gpu-fast (gpu_visit5a.sh's e2e, mode nobf16, SEEDS
#           default "0 1", 3e7 steps, each run searched; compare with docs/results/e2e12_h100);
#   budget: the paper's budget, 3e9 cheetah steps with --preset gpu-fast, quick evaluation every 500
#           iterations; SIGTERM at BUDGET_S (default 570 s) checkpoints it, and calling the part
#           again on the same warm machine resumes it; budget.tar.gz holds the run without checkpoints;
#   table:  the cheetah's table (a) to (d), compiled and every flag (on an H200: the H200 table).
. "$(dirname "$0")/gpu_lib.sh"
here=$(dirname "$0")
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
table() {  # ROBOT VARIANTS
  timeout ${BENCH_S:-400} python benchmarks/throughput.py --robot $1 --worlds 16384 --repeats 3 --stages env,train \
    --variants $2 --archs mdh --json $OUT/throughput12_$1.json 2>&1 | quiet | tee $OUT/throughput12_$1.log | tail -4; }
for part in ${PARTS:-walker seeds}; do
  case $part in
    walker) table walker compiled,nobf16,collect_compile ;;
    seeds) TRAIN_S=${TRAIN_S:-240} PARTS=e2e E2E_ROBOT=walker E2E_MODES=nobf16 SEEDS="${SEEDS:-0 1}" E2E_STEPS=3e7 \
             PARETO=1 bash $here/gpu_visit5a.sh | tail -12 ;;
    budget) run=/tmp/budget_cheetah
            new="--preset gpu-fast --run-dir $run --eval-every 500 --checkpoint-every 500"  # a resumed run keeps them
            if [ -f $run/checkpoint.pt ]; then new="--resume $run"; fi
            timeout -s TERM ${BUDGET_S:-570} python -m mocha_torch train cheetah $new --steps 3e9 --progress false \
              2>&1 | quiet | tee -a $OUT/budget.log | tail -3
            keep $run $OUT/budget.tar.gz ;;
    table) table cheetah compiled,collect_compile ;;
  esac
done
