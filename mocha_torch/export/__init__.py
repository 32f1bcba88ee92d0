"""A designed robot with its controller, out of mocha-torch (`mocha-torch export`, docs/export.md):
robot.xml (its MJCF), policy.onnx (`H(w~, d)` with the observation normaliser, raw observation in,
control out) and bundle.json (the design, trade-off, observation layout, timestep, measured returns)."""

from mocha_torch.extras import require

require("export", "mocha_torch.export")

from mocha_torch.export.bundle import FILES, export_bundle  # noqa: E402
from mocha_torch.export.policy import DeployedPolicy  # noqa: E402

__all__ = ["FILES", "DeployedPolicy", "export_bundle"]
