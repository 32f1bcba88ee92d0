#!/usr/bin/env bash
# GPU visit 10 (issue 5): the rollout's values in one pass after its steps, the bf16 acting
# weights cast once per rollout, and the compiled rollout step (`collect_compile`)
# (docs/performance.md, "The rollout's kernels"). PARTS, in this order:
#   ab:      the cheetah MDH's training stages with this code (compiled, bf16, collect_compile),
#            then with the code before the change on the same machine (compiled, bf16; OLD,
#            default .devstack/old, made by `git archive e71d82a mocha_torch envs | tar -x -C .devstack/old`);
#            AB_NEW, AB_OLD (the variants of each) and AB_TAG (the files' names) serve later visits;
#   profile, bench, walker, e2e: gpu_visit9.sh's parts with every flag: the iteration profiled
#            with the trace's kernel summary; the whole table, MDH and MDMLP, bf16 against
#            collect_compile; learning runs (3e7 steps, SEEDS, default "0 1"), each searched.
. "$(dirname "$0")/gpu_lib.sh"
here=$(dirname "$0")
for part in ${PARTS:-ab profile}; do
  case $part in
    ab) PARTS=bench VARIANTS=${AB_NEW:-compiled,bf16,collect_compile} ARCHS=mdh TAG=${AB_TAG:-ab}_new bash $here/gpu_visit7.sh | tail -4
        ( export PYTHONPATH=$PWD/${OLD:-.devstack/old}:$PYTHONPATH  # for this part only
          # as the scripts import it; stop if that is the checkout's (OLD not carried: twelfth session)
          (cd benchmarks && python -c "import mocha_torch, sys; print('the code before:', mocha_torch.__file__); \
sys.exit('/.devstack/' not in mocha_torch.__file__)") || { echo "OLD (${OLD:-.devstack/old}) is not what imports: carry it"; exit 1; }
          PARTS=bench VARIANTS=${AB_OLD:-compiled,bf16} ARCHS=mdh TAG=${AB_TAG:-ab}_old bash $here/gpu_visit7.sh | tail -4 ) ;;
    *) PARTS=$part VARIANTS=bf16,collect_compile TAG=collect E2E_MODES=collect \
         PROFILE_FLAGS="--compile --fused-adam --bf16 --collect-compile" bash $here/gpu_visit9.sh ;;
  esac
done
