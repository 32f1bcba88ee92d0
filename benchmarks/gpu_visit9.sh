#!/usr/bin/env bash
# GPU visit 9 (issue 5): the fused Adam and the bf16 hidden layers (docs/performance.md, "The
# fused Adam and bf16"), and what the eighth visit left. PARTS, in this order:
#   sigterm: gpu_visit8.sh's stop check of a compiled, captured run (checkpoint after SIGTERM);
#   bench:   the cheetah's training stages, compiled against fused against bf16, one process;
#   profile: the bf16 iteration's profile, full kernel names (tables in a tarball);
#   mlp:     gpu_visit8.sh's MDMLP learning run with the compiled update, to the end, searched;
#   e2e:     bf16 learning runs (3e7 steps, SEEDS, default "0 1"), each searched, against the
#            compiled runs of docs/results/e2e_compiled_h100;
#   walker:  the walker's stages, as bench.
# VARIANTS, PROFILE_FLAGS, E2E_MODES and TAG change what bench/walker, profile and e2e run
# (gpu_visit10.sh sets them).
. "$(dirname "$0")/gpu_lib.sh"
here=$(dirname "$0")
for part in ${PARTS:-sigterm bench profile mlp e2e walker}; do
  case $part in
    sigterm|mlp) PARTS=$part bash $here/gpu_visit8.sh | tail -4 ;;
    bench|walker) ROBOT=$([ $part = walker ] && echo walker || echo ${ROBOT:-cheetah}) PARTS=bench \
           VARIANTS=${VARIANTS:-compiled,fused,bf16} TAG=${TAG:-bf16} bash $here/gpu_visit7.sh | tail -8 ;;
    profile) PARTS=profile PROFILE_FLAGS="${PROFILE_FLAGS:---compile --fused-adam --bf16}" TAG=${TAG:-bf16} \
               bash $here/gpu_visit7.sh | grep "^==" ;;
    e2e) PARTS=e2e SEEDS="${SEEDS:-0 1}" E2E_MODES=${E2E_MODES:-bf16} E2E_STEPS=3e7 PARETO=1 TRAIN_S=${TRAIN_S:-150} \
           bash $here/gpu_visit5a.sh | tail -9 ;;
  esac
done
