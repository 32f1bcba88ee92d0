#!/usr/bin/env bash
# GPU visit 4, part 1 (issues 5, 7): every throughput stage on one card, fp32 against TF32,
# where an iteration's time goes, and torchrun's 1-rank overhead. Results land in $OUT as
# each step ends, so a run cut short still returns what it did.
# Set-up on the shared machines (moocore needs .devstack/c): docs/performance.md.
. "$(dirname "$0")/gpu_lib.sh"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
python benchmarks/throughput.py --robot cheetah --worlds 16384 --repeats 3 --variants fp32,tf32 \
  --json $OUT/throughput_cheetah.json 2>&1 | quiet | tee $OUT/throughput_cheetah.log | tail -4
for p in "" "--tf32"; do
  python benchmarks/profile_iteration.py --robot cheetah $p --out $OUT/profile${p:+_tf32} 2>&1 | quiet \
    > $OUT/profile${p:+_tf32}.log
  grep "^==" $OUT/profile${p:+_tf32}.log
done
gzip -f $OUT/profile*/*_trace.json
python benchmarks/torchrun_overhead.py --steps 2e7 --json $OUT/torchrun.json 2>&1 | quiet | tail -3 | tee $OUT/torchrun.log
python benchmarks/throughput.py --robot walker --worlds 16384 --repeats 2 --variants fp32,tf32 \
  --json $OUT/throughput_walker.json 2>&1 | quiet | tee $OUT/throughput_walker.log | tail -3
