"""The torch environment: batched worlds of one robot, a design per world, vector rewards."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from envs import get_robot
from envs.parametric import ParametricRobot, StepContext
from mocha_torch.checks import as_float_tensor, check_tensor
from mocha_torch.sim.design_fields import compile_designs
from mocha_torch.sim.simulator import BatchedSimulator
from mocha_torch.streams import seed_draws

# A state this far out is a simulation that blew up, even if it is still finite.
DIVERGED_QPOS, DIVERGED_QVEL = 1e4, 1e4


@dataclass
class SimConfig:
    """Simulation options beyond the robot's own."""

    nconmax: int | None = None
    """Contacts allocated per world; default: the worst case over every geom pair."""
    njmax: int | None = None
    """Constraint rows allocated per world; default: the worst case for `nconmax` contacts."""
    check_inputs: bool = True
    """Validate actions every step (shape, device, finite). Costs a host sync per step."""
    compile_step: bool = False
    """Run the step's torch work after the physics (rewards, terminations, observations,
    automatic resets: some fifty small kernels) through ``torch.compile``, which fuses it into a
    few. The first steps compile (seconds). Needs Inductor: a C++ compiler on the CPU, Triton on
    the GPU."""


class MochaEnv:
    """`num_worlds` worlds of one robot, each with its own design, as torch tensors.

    A world that terminates or reaches the time limit restarts automatically with its
    design. `step` returns `obs [N, obs_dim]`, `rewards [N, n_obj]`, `terminated [N]`,
    `truncated [N]` and `info` with `final_obs [N, obs_dim]` (the observation before any
    automatic reset, for bootstrapping) and `diverged [N]` (worlds whose state blew up and
    were reset; their rewards are zero).

    `seed` seeds the generator of the resets' random draws; a sequence of seeds (stacked seeds)
    splits the worlds into as many equal blocks, each drawing from its own generator what an env
    of that block's worlds alone would (`generators`, one per block).
    """

    def __init__(self, robot: ParametricRobot, num_worlds: int, device: str | torch.device = "cpu",
                 seed: int | Sequence[int] = 0, sim: SimConfig | None = None):
        seeds = _seed_list(seed, num_worlds)
        if sim is not None and not isinstance(sim, SimConfig):
            raise TypeError(f"sim must be a SimConfig or None, got {type(sim).__name__}.")
        self.robot = robot
        self.device = resolve_device(device)
        self.cfg = sim or SimConfig()
        self.sim = BatchedSimulator(robot, num_worlds, self.device, self.cfg.nconmax, self.cfg.njmax)
        self.num_worlds = num_worlds
        self.design_dim, self.action_dim = robot.design_dim, self.sim.nu
        self.obs_dim = self.sim.nq - robot.root.unobserved + self.sim.nv
        self.objective_names, self.n_obj = robot.objective_names, robot.n_obj
        self.generators = [torch.Generator(device=self.device).manual_seed(s) for s in seeds]
        n, nq = num_worlds, self.sim.nq
        self.noise_low, self.noise_high = _noise_bounds(robot, self.sim.base_model.jnt_range, self.device)
        self.episode_step = torch.zeros(n, dtype=torch.long, device=self.device)
        self.designs = torch.zeros(n, robot.design_dim, device=self.device)
        self.start_qpos = torch.zeros(n, nq, device=self.device)
        self.start_root_xpos = torch.zeros(n, 3, device=self.device)
        self.root_xpos = torch.zeros(n, 3, device=self.device)  # StepContext.root_xpos_before of the next step
        self.site_ids = torch.tensor([self.sim.base_model.site(name).id for name in robot.sites],
                                     dtype=torch.long, device=self.device)
        self.set_designs(torch.as_tensor(robot.original_design(), dtype=torch.float32).expand(n, -1))
        # fullgraph: a graph break could hide a host sync; shapes are fixed by num_worlds.
        self._after_physics = (torch.compile(self._after_physics, fullgraph=True) if self.cfg.compile_step
                               else self._after_physics)

    # --- state ---------------------------------------------------------------------------
    @property
    def qpos(self) -> torch.Tensor:
        return self.sim.qpos

    @property
    def qvel(self) -> torch.Tensor:
        return self.sim.qvel

    # --- designs and resets ----------------------------------------------------------------
    def set_designs(self, designs) -> None:
        """Give world `n` the design `designs[n]` ([N, design_dim] in [0, 1]); call `reset` next.

        Each distinct design is compiled once with C MuJoCo on the host and written into the
        batched model arrays; nothing is recompiled or re-captured on the device.
        """
        d = as_float_tensor(designs, "designs", "cpu")
        expected = (self.num_worlds, self.design_dim)
        if d.shape != expected:
            raise ValueError(f"designs must have shape {expected} (num_worlds, design_dim); got {tuple(d.shape)}.")
        host = d.detach().cpu().double().numpy()
        if not np.all(np.isfinite(host)) or host.min() < 0 or host.max() > 1:
            raise ValueError("designs must lie in [0, 1] (finite); clip them with designs.clamp(0, 1).")
        unique, inverse = np.unique(host, axis=0, return_inverse=True)
        batch = compile_designs(self.robot, unique)
        inverse = torch.as_tensor(inverse.reshape(-1), device=self.device)
        self.sim.write_designs(batch, inverse)
        # in place: a captured rollout (TrainConfig.speed.collect_cuda_graph) reads these addresses
        self.designs.copy_(d)
        self.start_qpos.copy_(torch.as_tensor(batch.start_qpos, dtype=torch.float32, device=self.device)[inverse])
        self.start_root_xpos.copy_(torch.as_tensor(batch.start_root_xpos, dtype=torch.float32,
                                                   device=self.device)[inverse])

    def reset(self, noise: torch.Tensor | None = None) -> torch.Tensor:
        """Restart every world with its design; returns `obs [N, obs_dim]`. `noise`: the uniform draw
        `[N, nq - root nq]` of the start's joint noise, one per link joint (default: from this env's
        generator)."""
        if noise is not None:
            check_tensor(noise, "noise", self.reset_noise_shape, self._noise_dims, self.device,
                         "draw it uniformly in [0, 1)")
        self._reset_worlds(torch.ones(self.num_worlds, dtype=torch.bool, device=self.device), noise)
        self.sim.overflow.zero_()
        return self.observe()

    @property
    def reset_noise_shape(self) -> tuple[int, int]:
        return self.num_worlds, self.sim.nq - self.robot.root.nq

    @property
    def _noise_dims(self) -> str:
        return f"(num_worlds, nq - {self.robot.root.nq})"

    def reset_noise(self, out: torch.Tensor | None = None) -> torch.Tensor:
        """The uniform draw `[N, nq - root nq]` that one step's automatic resets use, each block's from
        its generator (a rollout may draw its steps' noise ahead: `step(..., reset_noise=)`)."""
        return seed_draws(torch.rand, self.generators, self.reset_noise_shape, self.device, out)

    def _reset_worlds(self, mask: torch.Tensor, u: torch.Tensor | None = None) -> None:
        """Start state plus uniform joint noise for the worlds in `mask [N]` (no host sync)."""
        u = self.reset_noise() if u is None else u
        qpos = self.start_qpos.clone()
        qpos[:, self.robot.root.nq:] += self.noise_low + u * (self.noise_high - self.noise_low)
        m = mask[:, None]
        sim = self.sim
        sim.qpos.copy_(torch.where(m, qpos, sim.qpos))
        self.root_xpos.copy_(torch.where(m, self.start_root_xpos, self.root_xpos))
        sim.qvel.masked_fill_(m, 0.0)
        sim.qacc_warmstart.masked_fill_(m, 0.0)
        sim.ctrl.masked_fill_(m, 0.0)
        sim.time.masked_fill_(mask, 0.0)
        self.episode_step.masked_fill_(mask, 0)

    def observe(self) -> torch.Tensor:
        """`[qpos[unobserved:], qvel]`, `[N, obs_dim]`: the planar robots' `[qpos[1:], clip(qvel,
        -10, 10)]`, the ant's `[qpos[2:], qvel]` (`ParametricRobot.root`, `qvel_obs_clip`)."""
        clip, qvel = self.robot.qvel_obs_clip, self.sim.qvel
        qvel = qvel if clip is None else qvel.clamp(-clip, clip)
        return torch.cat([self.sim.qpos[:, self.robot.root.unobserved:], qvel], dim=-1)

    # --- checkpointing ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Everything that determines the next steps: designs, physics state and counters (per world),
        each block's generator state (`generators`)."""
        sim = self.sim
        return {"designs": self.designs.clone(), "qpos": sim.qpos.clone(), "qvel": sim.qvel.clone(),
                "qacc_warmstart": sim.qacc_warmstart.clone(), "time": sim.time.clone(),
                "root_xpos": self.root_xpos.clone(), "episode_step": self.episode_step.clone(),
                "generators": [g.get_state() for g in self.generators]}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> torch.Tensor:
        """Restore `state_dict()`; returns the current observation."""
        self.set_designs(state["designs"])
        for name in ("qpos", "qvel", "qacc_warmstart", "time"):
            getattr(self.sim, name).copy_(state[name])
        if "root_xpos" in state:  # older checkpoints lack it: only the ant's rewards read it
            self.root_xpos.copy_(state["root_xpos"])
        self.episode_step.copy_(state["episode_step"])
        if len(state["generators"]) != len(self.generators):
            raise ValueError(f"{len(state['generators'])} generator states for {len(self.generators)} blocks of worlds")
        for generator, saved in zip(self.generators, state["generators"]):
            generator.set_state(saved)
        return self.observe()

    # --- stepping --------------------------------------------------------------------------
    def step(self, actions: torch.Tensor, reset_noise: torch.Tensor | None = None):
        """Apply `actions [N, action_dim]` in [-1, 1] for one control step; `reset_noise`, if
        given, is this step's `reset_noise()` drawn ahead."""
        if self.cfg.check_inputs:
            check_tensor(actions, "actions", (self.num_worlds, self.action_dim), "(num_worlds, action_dim)",
                         self.device, "check the policy's outputs (observation normaliser, exploding weights)")
            if reset_noise is not None:
                check_tensor(reset_noise, "reset_noise", self.reset_noise_shape, self._noise_dims, self.device,
                             "draw it with env.reset_noise()")
        # drawn first, which keeps the generator's order: the physics draws nothing
        reset_noise = self.reset_noise() if reset_noise is None else reset_noise
        action = self.robot.action_transform(actions)
        qpos_before = self.sim.qpos.clone()
        self.sim.ctrl.copy_(action)
        self.sim.step()
        return self._after_physics(qpos_before, action, reset_noise)

    def _after_physics(self, qpos_before: torch.Tensor, action: torch.Tensor, reset_noise: torch.Tensor):
        """`step`'s results from the state the physics left: rewards, terminations, the final
        observations, then the automatic resets (`SimConfig.compile_step` compiles this)."""
        qpos = self.sim.qpos
        ctx = StepContext(
            qpos_before=qpos_before, qpos=qpos, action=action, qfrc_actuator=self.sim.qfrc_actuator,
            site_z=self.sim.site_xpos[:, self.site_ids, 2], dt=self.sim.control_dt, start_qpos=self.start_qpos,
            root_xpos_before=self.root_xpos.clone(), root_xpos=self.sim.root_xpos,
        )
        diverged = ~(torch.isfinite(qpos).all(-1) & torch.isfinite(self.sim.qvel).all(-1))
        diverged |= (qpos.abs() > DIVERGED_QPOS).any(-1) | (self.sim.qvel.abs() > DIVERGED_QVEL).any(-1)
        rewards = torch.where(diverged[:, None], 0.0, self.robot.rewards(ctx))
        terminated = self.robot.terminated(ctx) | diverged
        self.episode_step += 1
        truncated = (self.episode_step >= self.robot.episode_length) & ~terminated
        final_obs = torch.where(diverged[:, None], 0.0, self.observe())
        self.root_xpos.copy_(self.sim.root_xpos)
        self._reset_worlds(terminated | truncated, reset_noise)
        info = {"final_obs": final_obs, "diverged": diverged}
        return self.observe(), rewards, terminated, truncated, info

    def check_overflow(self) -> None:
        """Raise if any world dropped contacts or constraints (one host sync; call once per rollout)."""
        self.sim.check_overflow()

def _noise_bounds(robot: ParametricRobot, jnt_range: np.ndarray, device) -> tuple[torch.Tensor, torch.Tensor]:
    """Each link joint's start noise bounds: [-noise, noise] about the start angle within the joint's
    range, so no world starts exactly on a limit (a knife edge where float32 and float64 disagree)."""
    start = np.array([link.joint.start for link in robot.links])
    low, high = (torch.as_tensor(jnt_range[len(robot.root.joint_types):, i] - start, dtype=torch.float32,
                                 device=device) for i in (0, 1))
    return torch.clamp(low, min=-robot.joint_noise), torch.clamp(high, max=robot.joint_noise)


def _seed_list(seed: int | Sequence[int], num_worlds: int) -> list[int]:
    """The seeds of an env's blocks of worlds: one seed, or a sequence that splits the worlds evenly."""
    seeds = list(seed) if isinstance(seed, (list, tuple, range)) else [seed]
    for s in seeds:
        if not isinstance(s, int) or isinstance(s, bool) or not -(2**63) <= s < 2**64:
            raise ValueError(f"seed must be an integer in [-2**63, 2**64) (a torch generator's seed), got {s!r}.")
    if not seeds:
        raise ValueError("seed must be an integer or a non-empty sequence of them (one per block of worlds).")
    if len(seeds) > 1 and num_worlds % len(seeds):
        raise ValueError(f"{len(seeds)} seeds cannot split {num_worlds} worlds into equal blocks.")
    return seeds


def resolve_device(device: str | torch.device) -> torch.device:
    """A torch device this stack runs on, or a ValueError saying which ones it does."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device {device!r} is not supported: use 'cpu' or 'cuda'.") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' was asked for but torch sees no GPU; use device='cpu'.")
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device {device!r} is not supported: use 'cpu' or 'cuda'.")
    return dev


def make_env(robot: str, num_worlds: int, device: str | torch.device = "cpu", seed: int = 0,
             sim: SimConfig | None = None) -> MochaEnv:
    """Batched environment of robot `robot`: a built-in name or a robot file `path/to/robot.py:NAME`."""
    return MochaEnv(get_robot(robot), num_worlds, device, seed, sim)
