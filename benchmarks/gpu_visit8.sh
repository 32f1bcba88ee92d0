#!/usr/bin/env bash
# GPU visit 8 (issue 5), what the eighth session left (docs/performance.md, "The compiled update"):
#   sigterm: a compiled, captured cheetah run stopped by `timeout -s TERM` after its first
#            iterations must print "received SIGTERM" and leave checkpoint.pt (the handlers are
#            installed again after every iteration, against Triton's);
#   mlp:     the MDMLP's learning run with both captures and the compiled update, to the end,
#            then its search (about 4 minutes of training and 2 of search on an H100);
#   walker:  the walker's training stages, captured against captured and compiled, one process.
# The walker's learning check is gpu_visit5a.sh's e2e part with E2E_ROBOT=walker E2E_MODES=compiled.
. "$(dirname "$0")/gpu_lib.sh"
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/card.txt
FAST="--tf32 true --ppo.cuda-graph true --collect-cuda-graph true --ppo.compile true --progress false"
case " ${PARTS:-sigterm mlp walker} " in *" sigterm "*)
  timeout -s TERM ${SIGTERM_AT_S:-90} python -m mocha_torch train cheetah $FAST --steps 3e9 --eval-every 0 \
    --checkpoint-every 1000 --run-dir /tmp/sigterm 2>&1 | quiet | tail -3 | tee $OUT/sigterm.log
  python -c "from mocha_torch.runner.checkpoint import load_checkpoint as l; \
print('checkpoint at iteration', l('/tmp/sigterm/checkpoint.pt')['iteration'])" 2>&1 | tail -1 | tee -a $OUT/sigterm.log ;; esac
case " ${PARTS:-sigterm mlp walker} " in *" mlp "*)
  r=/tmp/mlp_compiled_s0
  timeout -s TERM ${MLP_TRAIN_S:-330} python -m mocha_torch train cheetah --arch mlp --steps 3e7 --seed 0 $FAST \
    --eval-every 10 --checkpoint-every 1000 --run-dir $r 2>&1 | quiet | tail -2
  timeout ${MLP_PARETO_S:-240} python -m mocha_torch pareto $r --seeds 0 2>&1 | quiet | tail -1
  keep $r $OUT/mlp_compiled_s0.tar.gz ;; esac
case " ${PARTS:-sigterm mlp walker} " in *" walker "*)
  ROBOT=walker PARTS=bench bash "$(dirname "$0")/gpu_visit7.sh" | tail -4 ;; esac
