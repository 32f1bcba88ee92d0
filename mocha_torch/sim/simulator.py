"""The only place that talks to MuJoCo Warp: one batched model, a different design per world.

Builds the model and data once, writes designs into the batched model arrays (no
recompilation, no re-capture), captures the control step (all physics substeps) as one CUDA
graph on the GPU, and exposes torch views of the arrays (zero-copy).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from envs.builder import compile_design
from envs.parametric import ROOT_BODY, ParametricRobot
from mocha_torch.sim import MAX_COUNT
from mocha_torch.sim.design_fields import DesignBatch, design_fields
from mocha_torch.sim.warp_runtime import init_warp

# Solver iteration limits are expected with MO-Playground's low iteration counts; printing
# them costs a host sync per step. Contact and constraint overflows stay on.
EXPECTED_OVERFLOWS = mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS
FATAL_OVERFLOWS = int(mjw.OverflowType.ALL) & ~int(EXPECTED_OVERFLOWS)

# Most contacts MuJoCo generates for one pair of geoms, by (sorted) geom types.
_CAPSULE, _PLANE, _SPHERE = mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_SPHERE
_MAX_CONTACTS = {(_PLANE, _CAPSULE): 2, (_CAPSULE, _CAPSULE): 2, (_PLANE, _SPHERE): 1}
_MAX_CONTACTS_OTHER = 8


@dataclass(frozen=True)
class ContactCapacity:
    """Per-world contact and constraint-row capacity that no design can exceed."""

    nconmax: int
    njmax: int


def contact_capacity(model: mujoco.MjModel) -> ContactCapacity:
    """Worst case over every geom pair that may touch, whatever the design and the pose."""
    pairs = []
    for g1, g2 in itertools.combinations(range(model.ngeom), 2):
        b1, b2 = model.geom_bodyid[g1], model.geom_bodyid[g2]
        masks = (model.geom_contype[g1] & model.geom_conaffinity[g2]) | (
            model.geom_contype[g2] & model.geom_conaffinity[g1]
        )
        if b1 != b2 and masks:
            pairs.append((g1, g2, max(model.geom_condim[g1], model.geom_condim[g2])))
    pairs += [(model.pair_geom1[i], model.pair_geom2[i], model.pair_dim[i]) for i in range(model.npair)]
    nconmax, rows = 0, int(np.sum(model.jnt_limited))
    elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    for g1, g2, condim in pairs:
        types = tuple(sorted((int(model.geom_type[g1]), int(model.geom_type[g2]))))
        n = _MAX_CONTACTS.get(types, _MAX_CONTACTS_OTHER)
        nconmax += n
        rows += n * (int(condim) if elliptic else max(1, 2 * (int(condim) - 1)))  # friction cone rows per contact
    return ContactCapacity(nconmax=max(nconmax, 1), njmax=max(rows, 1))


def warp_device(device: torch.device) -> str:
    """Warp's name for a torch device."""
    if device.type == "cuda":
        return f"cuda:{device.index if device.index is not None else torch.cuda.current_device()}"
    if device.type == "cpu":
        return "cpu"
    raise ValueError(f"device {device} is not supported: use 'cpu' or 'cuda'.")


class BatchedSimulator:
    """`num_worlds` worlds of one robot, each world with its own design."""

    def __init__(self, robot: ParametricRobot, num_worlds: int, device: torch.device,
                 nconmax: int | None = None, njmax: int | None = None):
        if not isinstance(num_worlds, int) or isinstance(num_worlds, bool) or num_worlds < 1:
            raise ValueError(f"num_worlds must be a positive integer, got {num_worlds!r}.")
        for name, value in (("nconmax", nconmax), ("njmax", njmax)):
            if value is not None and (not isinstance(value, int) or isinstance(value, bool) or value < 1):
                raise ValueError(f"SimConfig.{name} must be None or a positive integer, got {value!r}.")
        self.robot, self.num_worlds, self.device = robot, num_worlds, device
        self.fields = design_fields(robot)
        self.base_model = compile_design(robot, robot.original_design())
        worst = contact_capacity(self.base_model)
        self.capacity = ContactCapacity(nconmax or worst.nconmax, njmax or worst.njmax)
        if num_worlds * max(self.capacity.nconmax, self.capacity.njmax) > MAX_COUNT:
            raise ValueError(f"num_worlds={num_worlds} worlds of {self.capacity.nconmax} contacts and "
                             f"{self.capacity.njmax} constraint rows each exceed the {MAX_COUNT} MuJoCo Warp holds "
                             f"(32-bit counts); use fewer worlds or a smaller SimConfig(nconmax=..., njmax=...).")
        self._wp_device = warp_device(device)
        init_warp()
        with wp.ScopedDevice(self._wp_device):
            self.model = mjw.put_model(self.base_model, batch_sizes={f: num_worlds for f in self.fields})
            self.model.opt.warn_overflow = int(self.model.opt.warn_overflow) & ~int(EXPECTED_OVERFLOWS)
            self.data = mjw.make_data(self.base_model, nworld=num_worlds,
                                      nconmax=self.capacity.nconmax, njmax=self.capacity.njmax)
        self.field_views = {f: wp.to_torch(getattr(self.model, f)) for f in self.fields}
        self.qpos = wp.to_torch(self.data.qpos)  # [N, nq]
        self.qvel = wp.to_torch(self.data.qvel)  # [N, nv]
        self.ctrl = wp.to_torch(self.data.ctrl)  # [N, nu]
        self.qacc_warmstart = wp.to_torch(self.data.qacc_warmstart)  # [N, nv]
        self.time = wp.to_torch(self.data.time)  # [N]
        # From the last substep's last forward pass (as after C MuJoCo's mj_step): the actuators'
        # joint forces and the positions of the state that substep started from (Euler) or of
        # its last Runge-Kutta stage (RK4).
        self.qfrc_actuator = wp.to_torch(self.data.qfrc_actuator)  # [N, nv]
        self.site_xpos = wp.to_torch(self.data.site_xpos)  # [N, nsite, 3]
        self.root_xpos = wp.to_torch(self.data.xpos)[:, self.base_model.body(ROOT_BODY).id]  # [N, 3], the torso's
        self.overflow = wp.to_torch(self.data.overflow)  # [N] bitmask, sticky until we clear it
        self._graph = None
        self._within_torch_graphs: list = []  # Warp's records of steps captured into torch graphs

    @property
    def nq(self) -> int:
        return self.base_model.nq

    @property
    def nv(self) -> int:
        return self.base_model.nv

    @property
    def nu(self) -> int:
        return self.base_model.nu

    @property
    def control_dt(self) -> float:
        return float(self.base_model.opt.timestep) * self.robot.control_substeps

    def write_designs(self, batch: DesignBatch, world_design: torch.Tensor) -> None:
        """Make world `n` design `world_design[n]` of `batch` (fields only; state untouched)."""
        index = world_design.to(self.device)
        for name, view in self.field_views.items():
            values = torch.as_tensor(batch.fields[name], dtype=view.dtype, device=self.device)
            view.copy_(values[index].reshape(view.shape))

    def _substeps(self) -> None:
        for _ in range(self.robot.control_substeps):
            mjw.step(self.model, self.data)

    def step(self) -> None:
        """Advance every world by one control step (all physics substeps)."""
        if self.device.type != "cuda":
            with wp.ScopedDevice(self._wp_device):
                self._substeps()
            return
        torch_stream = torch.cuda.current_stream(self.device)
        if torch.cuda.is_current_stream_capturing():
            # Inside a captured rollout (runner/rollout.py): its graph takes the substeps' kernels
            # on torch's capturing stream; a graph cannot be launched into a capturing stream.
            # No stream sync on entry: a wait on Warp's uncaptured stream breaks the capture
            # (CUDA error 905, seen on an H100).
            stream = wp.stream_from_torch(torch_stream)
            with wp.ScopedStream(stream, sync_enter=False), wp.ScopedCapture(stream=stream, external=True) as capture:
                self._substeps()
            self._within_torch_graphs.append(capture.graph)  # it owns what Warp allocated for those kernels
            return
        # Warp runs on its own stream (CUDA cannot capture torch's default stream), ordered
        # after torch's pending work and before torch's next work by stream waits, not syncs.
        warp_stream = wp.get_stream(self._wp_device)
        warp_stream.wait_stream(wp.stream_from_torch(torch_stream))
        with wp.ScopedStream(warp_stream):
            if self._graph is None:
                self._capture()
            wp.capture_launch(self._graph)
        torch_stream.wait_stream(wp.stream_to_torch(warp_stream))

    def _capture(self) -> None:
        # Kernels load on first launch, which a capture may not do: run one step first on a
        # copy of the state, then restore it (synchronised: this runs once).
        state = (self.qpos, self.qvel, self.qacc_warmstart, self.time, self.overflow)
        saved = [t.clone() for t in state]
        torch.cuda.synchronize(self.device)
        self._substeps()
        wp.synchronize_device(self._wp_device)
        for t, s in zip(state, saved):
            t.copy_(s)
        torch.cuda.synchronize(self.device)
        with wp.ScopedCapture() as capture:
            self._substeps()
        self._graph = capture.graph

    def check_overflow(self) -> None:
        """Raise if any world lost contacts or constraints since the last check (one host sync)."""
        bad = self.overflow & FATAL_OVERFLOWS
        if bool(bad.any()):
            worlds = torch.nonzero(bad).flatten()[:8].tolist()
            flags = mjw.OverflowType(int(bad[worlds[0]]))
            raise RuntimeError(
                f"MuJoCo Warp buffers overflowed ({flags!r}) in worlds {worlds}: contacts or "
                f"constraints were dropped. Capacity was nconmax={self.capacity.nconmax}, "
                f"njmax={self.capacity.njmax} per world; raise them with SimConfig(nconmax=..., njmax=...)."
            )
