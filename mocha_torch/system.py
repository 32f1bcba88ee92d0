"""The machine a run or a benchmark measured on, so that every figure can name it."""

from __future__ import annotations

import platform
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
