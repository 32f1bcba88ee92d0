#!/usr/bin/env bash
# GPU visit 5, part 1 (issue 5): the captured PPO update against the eager one (same weights
# after one update? time per update, fp32 and TF32), the captured rollout against the eager
# one (same steps? time per rollout), then end to end: cheetah MDH trainings of the same length
# with TF32, eager, with the captured update, and with both graphs (E2E_MODES), their quick
# evaluations the learning check (compare_runs.py on e2e_*.jsonl). PARTS: check, collect, e2e;
# ROBOTS: the robots of the rollout check.
. "$(dirname "$0")/gpu_lib.sh"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
case " ${PARTS:-check collect e2e} " in *" check "*)
  python benchmarks/cuda_graph_update.py --json $OUT/cuda_graph.json 2>&1 | quiet | tee $OUT/cuda_graph.log ;; esac
case " ${PARTS:-check collect e2e} " in *" collect "*)
  for robot in ${ROBOTS:-cheetah}; do
    timeout ${COLLECT_S:-200} python benchmarks/cuda_graph_collect.py --robot $robot --tf32 \
      --json $OUT/cuda_graph_collect_$robot.json 2>&1 | quiet | tee $OUT/cuda_graph_collect_$robot.log
  done ;; esac
case " ${PARTS:-check collect e2e} " in *" e2e "*) ;; *) exit 0 ;; esac
declare -A FLAGS=([eager]="" [update]="--ppo.cuda-graph true" [both]="--ppo.cuda-graph true --collect-cuda-graph true")
for mode in ${E2E_MODES:-eager update both}; do
  timeout -s TERM ${TRAIN_S:-120} python -m mocha_torch train cheetah --run-dir /tmp/e2e_$mode --steps ${E2E_STEPS:-5e7} \
    --tf32 true ${FLAGS[$mode]} --progress false --eval-every 10 --checkpoint-every 1000 2>&1 | quiet \
    > $OUT/e2e_$mode.log
  cp /tmp/e2e_$mode/history.jsonl $OUT/e2e_$mode.jsonl
done
python - <<PY
import statistics
from mocha_torch.plots import read_history
for mode in "${E2E_MODES:-eager update both}".split():
    train, evals = read_history("$OUT/e2e_%s.jsonl" % mode)
    rows = train[2:]  # the first iterations compile and capture
    med = lambda k: statistics.median(r[k] for r in rows)
    print(f"{mode}: {len(train)} iterations, median {med('charts/env_steps_per_s'):.3e} env steps/s, "
          f"collect {med('charts/collect_s'):.4f} s, update {med('charts/learn_s'):.4f} s, "
          f"last value loss {rows[-1]['losses/value_loss']:.1f}")
    print("  quick-evaluation hypervolumes:", " ".join(f"{r['eval/hypervolume']:.3g}" for r in evals))
PY
