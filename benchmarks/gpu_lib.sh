# Shared by the gpu_visit scripts (sourced): fail a pipe on any failing command, and drop
# Warp's start-up and kernel-load lines from what goes to the logs.
set -o pipefail
quiet() { grep -v -E "Warp CUDA warning|Module .* load on device|^Warp [0-9]" ; }
