"""The machine a run or a benchmark measured on, so that every figure can name it."""

from __future__ import annotations

import platform
import resource
from pathlib import Path

import torch


def device_name(device: torch.device) -> str:
    """The GPU's name, or the CPU's model."""
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    cpuinfo = Path("/proc/cpuinfo")
    models = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
              if line.startswith("model name")] if cpuinfo.exists() else []
    return models[0] if models else platform.processor() or platform.machine()


def versions() -> dict[str, str | None]:
    """Python, CUDA (None on a CPU build of torch) and the simulation stack."""
    import mujoco
    import mujoco_warp
    import warp

    return {"torch": torch.__version__, "warp": warp.__version__, "mujoco": mujoco.__version__,
            "mujoco_warp": mujoco_warp.__version__, "python": platform.python_version(), "cuda": torch.version.cuda}


def host_memory_mib() -> tuple[float, float]:
    """(current, peak) resident memory of this process in MiB."""
    try:
        status = Path("/proc/self/status").read_text()
        kib = {line.split(":")[0]: int(line.split()[1]) for line in status.splitlines()
               if line.startswith(("VmRSS", "VmHWM"))}
        return kib["VmRSS"] / 1024, kib["VmHWM"] / 1024
    except (OSError, KeyError):
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
        return peak, peak


def memory_gib(device: torch.device) -> dict[str, float]:
    """This process's memory now, in GiB: host RSS, and on a GPU the card's used memory and torch's peak.

    The card's used memory (total minus free) counts Warp's buffers and every allocator's cache, which
    torch's own counters miss; on a card shared with other processes it counts theirs too.
    """
    out = {"host_rss_gib": host_memory_mib()[0] / 1024}
    if device.type == "cuda":
        free, total = torch.cuda.mem_get_info(device)
        out["gpu_used_gib"] = (total - free) / 2**30
        out["torch_peak_gib"] = torch.cuda.max_memory_allocated(device) / 2**30
    return out
