#!/usr/bin/env bash
# GPU visit 7 (issue 5): ppo.compile on the captured path. The cheetah's training stages with
# both captures, without and with the compiled loss, in one process (throughput.py --variants
# graphs,compiled), then the profile of the compiled, captured iteration. The learning check is
# gpu_visit5a.sh's e2e part with E2E_MODES including compiled. PARTS: bench, profile.
. "$(dirname "$0")/gpu_lib.sh"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
echo "C compiler for Triton's launcher: $(command -v cc gcc | head -1)" | tee -a $OUT/card.txt
case " ${PARTS:-bench profile} " in *" bench "*)
  timeout ${BENCH_S:-360} python benchmarks/throughput.py --robot ${ROBOT:-cheetah} --worlds 16384 --repeats ${REPEATS:-3} \
    --stages train --variants graphs,compiled --json $OUT/throughput_compiled_${ROBOT:-cheetah}.json 2>&1 | quiet \
    | tee $OUT/throughput_compiled.log ;; esac
case " ${PARTS:-bench profile} " in *" profile "*)
  timeout ${PROFILE_S:-200} python benchmarks/profile_iteration.py --tf32 --graphs --compile 2>&1 | quiet \
    | tee $OUT/profile_compiled.log ;; esac
