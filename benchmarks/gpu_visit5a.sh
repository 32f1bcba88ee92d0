#!/usr/bin/env bash
# GPU visit 5, part 1 (issue 5): the captured PPO update against the eager one (same weights
# after one update? time per update, fp32 and TF32), the captured rollout against the eager
# one (same steps? time per rollout), then end to end: cheetah (or E2E_ROBOT) MDH trainings of
# the same length with TF32, eager, with the captured update, and with both graphs (E2E_MODES),
# one per seed of SEEDS (mode compiled: both graphs and ppo.compile; fused: and ppo.fused_adam;
# bf16: and bf16; collect: and collect_compile; nobf16: collect without bf16); PARETO=1 also searches each run's Design Pareto front (the default
# search, search seed 0), for benchmarks/learning_check.py. Their files come back in
# e2e.tar.gz. PARTS: check, collect, profile (profile_iteration.py of the captured iteration),
# e2e; ROBOTS: the robots of the rollout check.
. "$(dirname "$0")/gpu_lib.sh"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
case " ${PARTS:-check collect e2e} " in *" check "*)
  python benchmarks/cuda_graph_update.py --json $OUT/cuda_graph.json 2>&1 | quiet | tee $OUT/cuda_graph.log ;; esac
case " ${PARTS:-check collect e2e} " in *" collect "*)
  for robot in ${ROBOTS:-cheetah}; do
    timeout ${COLLECT_S:-200} python benchmarks/cuda_graph_collect.py --robot $robot --tf32 \
      --json $OUT/cuda_graph_collect_$robot.json 2>&1 | quiet | tee $OUT/cuda_graph_collect_$robot.log
  done ;; esac
case " ${PARTS:-check collect e2e} " in *" profile "*)
  timeout ${PROFILE_S:-200} python benchmarks/profile_iteration.py --tf32 --graphs 2>&1 | quiet | tee $OUT/profile_graphs.log ;; esac
case " ${PARTS:-check collect e2e} " in *" e2e "*) ;; *) exit 0 ;; esac
BOTH="--ppo.cuda-graph true --collect-cuda-graph true"
declare -A FLAGS=([eager]="" [update]="--ppo.cuda-graph true" [both]="$BOTH" [compiled]="$BOTH --ppo.compile true")
FLAGS[fused]="${FLAGS[compiled]} --ppo.fused-adam true"; FLAGS[bf16]="${FLAGS[fused]} --bf16 true"
FLAGS[collect]="${FLAGS[bf16]} --collect-compile true"; FLAGS[nobf16]="${FLAGS[fused]} --collect-compile true"
RUNS=""; E=/tmp/e2e_out; mkdir -p $E  # packed into one archive: a command brings back at most 8 files
for seed in ${SEEDS:-0}; do
  for mode in ${E2E_MODES:-eager update both}; do
    run=e2e_${mode}_s$seed${E2E_ROBOT:+_$E2E_ROBOT}; RUNS="$RUNS $run"  # the robot in the name: one machine may run both
    timeout -s TERM ${TRAIN_S:-120} python -m mocha_torch train ${E2E_ROBOT:-cheetah} --run-dir /tmp/$run --steps ${E2E_STEPS:-5e7} \
      --seed $seed --tf32 true ${FLAGS[$mode]} --progress false --eval-every 10 --checkpoint-every 1000 2>&1 | quiet \
      > $E/$run.log
    cp /tmp/$run/history.jsonl $E/$run.jsonl; cp /tmp/$run/system.jsonl $E/$run.system.jsonl
    if [ "${PARETO:-0}" = 1 ]; then
      timeout ${PARETO_S:-150} python -m mocha_torch pareto /tmp/$run --seeds 0 2>&1 | quiet > $E/pareto_$run.log
      cp /tmp/$run/pareto/summary.json $E/pareto_$run.json
    fi
    tar czf $OUT/e2e.tar.gz.tmp -C $E . && mv $OUT/e2e.tar.gz.tmp $OUT/e2e.tar.gz
  done
done
python - <<PY
import os
from mocha_torch.plots import median_over_iterations, read_history
for run in "$RUNS".split():
    train, evals = read_history("$E/%s.jsonl" % run)
    med = lambda k: median_over_iterations(train, k)
    print(f"{run}: {len(train)} iterations, median {med('charts/env_steps_per_s'):.3e} env steps/s, "
          f"collect {med('charts/collect_s'):.4f} s, update {med('charts/learn_s'):.4f} s, "
          f"last value loss {train[-1]['losses/value_loss']:.1f}")
    print("  quick-evaluation hypervolumes:", " ".join(f"{r['eval/hypervolume']:.3g}" for r in evals))
    if os.path.exists("$E/pareto_%s.json" % run):
        print("  pareto:", open("$E/pareto_%s.log" % run).read().strip().splitlines()[-1])
PY
