#!/usr/bin/env bash
# GPU visit 7 (issue 5): ppo.compile on the captured path. The cheetah's training stages with
# both captures, without and with the compiled loss, in one process (throughput.py --variants
# graphs,compiled), then the profile of the compiled, captured iteration. The learning check is
# gpu_visit5a.sh's e2e part with E2E_MODES including compiled. PARTS: bench, profile; VARIANTS
# and ARCHS (throughput.py's), PROFILE_FLAGS (profile_iteration.py's besides --tf32 --graphs)
# TAG (the files' names) and STAGES (throughput.py's, default train) serve later visits.
. "$(dirname "$0")/gpu_lib.sh"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
echo "C compiler for Triton's launcher: $(command -v cc gcc | head -1)" | tee -a $OUT/card.txt
case " ${PARTS:-bench profile} " in *" bench "*)
  timeout ${BENCH_S:-360} python benchmarks/throughput.py --robot ${ROBOT:-cheetah} --worlds 16384 --repeats ${REPEATS:-3} \
    --stages ${STAGES:-train} --variants ${VARIANTS:-graphs,compiled} --archs ${ARCHS:-mdh,mlp} --json $OUT/throughput_${TAG:-compiled}_${ROBOT:-cheetah}.json \
    2>&1 | quiet | tee $OUT/throughput_${TAG:-compiled}_${ROBOT:-cheetah}.log ;; esac
case " ${PARTS:-bench profile} " in *" profile "*)
  timeout ${PROFILE_S:-200} python benchmarks/profile_iteration.py --tf32 --graphs ${PROFILE_FLAGS:---compile} \
    --out /tmp/profile_${TAG:-compiled} 2>&1 | quiet | tee $OUT/profile_${TAG:-compiled}.log
  tar czf $OUT/profile_${TAG:-compiled}_tables.tar.gz -C /tmp/profile_${TAG:-compiled} --exclude='*trace.json' . ;; esac
