# Shared by the gpu_visit scripts (sourced): fail a pipe on any failing command, and drop
# Warp's start-up and kernel-load lines from what goes to the logs.
set -o pipefail
quiet() { grep -v -E "Warp CUDA warning|Module .* load on device|^Warp [0-9]" ; }

# keep RUN TARBALL: the run directory without its checkpoints (too large to bring back).
keep() { tar czf $2.tmp -C $1 --exclude='checkpoint*.pt' . && mv $2.tmp $2; }

# front_trajectories RUN DEST TRADEOFF: rollouts for videos (rendered later, anywhere) of each
# objective's best entry of RUN's Design Pareto front, and of the generalist at TRADEOFF.
front_trajectories() {
  local run=$1 dest=$2 tradeoff=$3 o i
  mkdir -p $dest
  for o in $(python -c "import json; print(*json.load(open('$run/pareto/front.json'))['objectives'])"); do
    i=$(python -c "import json; f=json.load(open('$run/pareto/front.json'))['front']; \
print(max(range(len(f)), key=lambda i: f[i]['return_$o']))")
    timeout 60 python -m mocha_torch render $run --from-set $run/pareto/front.json --index $i \
      --save-trajectory $dest/$o.npz --no-video 2>&1 | quiet | tail -1
  done
  timeout 60 python -m mocha_torch render $run --from-set $run/generalist/generalist.json --index 0 \
    --tradeoff $tradeoff --save-trajectory $dest/generalist.npz --no-video 2>&1 | quiet | tail -1
}
