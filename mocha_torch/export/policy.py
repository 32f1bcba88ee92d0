"""The deployable policy of one (trade-off, design): a small torch module, written as ONNX."""

from __future__ import annotations

import contextlib
import copy
import io
import logging
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from mocha_torch.networks.normalizer import apply_affine
from mocha_torch.policy import TrainedPolicy
from mocha_torch.policy.context_policy import deterministic_action

OBS_INPUT, ACTION_OUTPUT = "obs", "action"
"""The names of policy.onnx's input (raw observations `[B, obs_dim]`) and output (controls `[B, A]`)."""


class DeployedPolicy(nn.Module):
    """`H(w, d)` on its own: raw observations `[B, obs_dim]` -> the deterministic action `[B, A]`,
    `ContextPolicy.deterministic` of one context as plain layers, with the robot's action transform
    applied (what the motors receive).

    The observation normaliser's statistics are constants. For the MDH `net` is the base network
    that the hypernetwork generated for `(w, d)`; for the MDMLP the whole MLP, with the context
    `[w, d]` a constant input beside the observation. The output layer keeps only the rows of
    `loc` (the Gaussian's scale is not needed to act)."""

    def __init__(self, run: TrainedPolicy, tradeoff, design):
        super().__init__()
        policy = run.policy(tradeoff, design)  # refuses a trade-off off the simplex, a design outside [0, 1]
        normalizer, actor = run.policy.normalizer, run.policy.actor
        mean, inv_std = normalizer.affine(torch.float32)  # as normalize computes them: bitwise its results
        self.register_buffer("mean", mean.cpu())
        self.register_buffer("inv_std", inv_std.cpu())
        self.clip = normalizer.clip
        self.action_dim = actor.action_dim
        self.action_transform = run.robot.action_transform
        if run.policy.arch == "mlp":
            layers = list(copy.deepcopy(actor.net))
            self.register_buffer("context", policy.params.float().cpu())  # [1, n_obj + design_dim]
        else:
            layers = base_layers(policy.params)
            self.context = None
        layers[-1] = loc_rows(layers[-1], self.action_dim)
        self.net = nn.Sequential(*layers).float().cpu().eval()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.action_transform(deterministic_action(self.normalize, self.loc, obs))

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        return apply_affine(obs, self.mean, self.inv_std, self.clip)

    def loc(self, x: torch.Tensor) -> torch.Tensor:
        """The network's `loc` for normalised observations `x [B, obs_dim]` (and the MDMLP's context)."""
        if self.context is not None:
            x = torch.cat([x, self.context.expand(x.shape[0], -1)], dim=-1)
        return self.net(x)


def base_layers(params) -> list[nn.Module]:
    """The generated base network of one context (`[(weight [1, out, in], bias [1, out]), ...]`) as
    `nn.Linear` layers with SiLU between them, as `networks.functional.apply_base` runs it."""
    layers: list[nn.Module] = []
    for weight, bias in params:
        linear = nn.Linear(weight.shape[2], weight.shape[1])
        with torch.no_grad():
            linear.weight.copy_(weight[0])
            linear.bias.copy_(bias[0])
        layers += [linear, nn.SiLU()]
    return layers[:-1]


def loc_rows(output: nn.Linear, action_dim: int) -> nn.Linear:
    """The actor's output layer cut to its first `action_dim` outputs, `loc` (`distributions.loc_scale`)."""
    linear = nn.Linear(output.in_features, action_dim)
    with torch.no_grad():
        linear.weight.copy_(output.weight[:action_dim])
        linear.bias.copy_(output.bias[:action_dim])
    return linear


def onnx_bytes(policy: DeployedPolicy, obs_dim: int) -> bytes:
    """`policy` as one self-contained ONNX model (weights inside) with a dynamic batch dimension."""
    example = torch.zeros(4, obs_dim)
    batch = torch.export.Dim("batch")
    with tempfile.TemporaryDirectory() as folder, _quiet_exporter():
        path = Path(folder) / "policy.onnx"
        torch.onnx.export(policy, (example,), path, input_names=[OBS_INPUT], output_names=[ACTION_OUTPUT],
                          dynamic_shapes={"obs": {0: batch}}, dynamo=True, external_data=False, verbose=False)
        return path.read_bytes()


@contextlib.contextmanager
def _quiet_exporter():
    """The exporter's progress lines, its notes on torchvision operators and deprecation warnings
    are not the user's business."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def onnx_actions(model: bytes, obs: np.ndarray) -> np.ndarray:
    """policy.onnx's actions `[B, A]` for raw observations `obs [B, obs_dim]`, by ONNX Runtime."""
    import onnxruntime

    session = onnxruntime.InferenceSession(model, providers=["CPUExecutionProvider"])
    return session.run([ACTION_OUTPUT], {OBS_INPUT: np.asarray(obs, dtype=np.float32)})[0]


def probe_observations(run: TrainedPolicy, count: int = 256, seed: int = 0) -> np.ndarray:
    """`count` observations `[count, obs_dim]` spread as the run saw them (its normaliser's mean and
    standard deviation, out to 4 deviations, into the clipped range)."""
    rng = np.random.default_rng(seed)
    normalizer = run.policy.normalizer
    mean, std = (t.double().cpu().numpy() for t in (normalizer.mean, normalizer.var.sqrt()))
    return (mean + std * rng.uniform(-4, 4, (count, len(mean)))).astype(np.float32)
