"""Soak test of the real environments: a long run at the edges of the design space.

Alternates the robots (`--robots`, default cheetah and walker; any robot, the ant's 8-dimensional
design included) every cycle; each cycle gives every world a new design (half of them corners of
{0,1}^D, the rest uniform in [0,1]^D), resets, and steps `--reset-every`
control steps with full-magnitude actions (uniform in [-1,1], bang-bang with random switching
times, saturated at +-1, or flipping sign every step, a quarter of the worlds each). Every
`--check-every` steps it reads back: non-finite observations, rewards and final observations,
worlds reported diverged, contact/constraint overflow (`env.check_overflow()`), and the
process's resident memory (RSS). Prints a summary table; exits 1 on any non-finite value or
overflow.

    python benchmarks/soak.py --minutes 20                  # CPU, the long run
    python benchmarks/soak.py --minutes 1 --worlds 32       # a quick check
    python benchmarks/soak.py --minutes 60 --device cuda --worlds 4096
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

import mocha_torch as mt
from mocha_torch.system import host_memory_mib as rss_mib

ACTION_MODES = ("uniform", "bang-bang", "saturated", "chatter")


@dataclass
class Tally:
    """What one robot's worlds did over the run."""

    cycles: int = 0
    env_steps: int = 0  # env.step calls
    world_steps: int = 0  # control steps summed over worlds
    designs: int = 0  # designs set (set_designs + reset, per world)
    episodes: int = 0  # terminated or truncated
    diverged: int = 0  # worlds reported in info["diverged"] (reset by the env)
    nonfinite_obs: int = 0
    nonfinite_rewards: int = 0
    nonfinite_final_obs: int = 0
    overflows: list[str] = field(default_factory=list)
    max_abs_qvel: float = 0.0
    seconds: float = 0.0


def corner_designs(design_dim: int) -> torch.Tensor:
    """All 2^design_dim corners of the design box, [2^D, D]."""
    return torch.tensor(list(itertools.product((0.0, 1.0), repeat=design_dim)))


class Actions:
    """Full-magnitude actions for `[N, A]`: world `n` uses mode `n % 4` of `ACTION_MODES`."""

    def __init__(self, n: int, a: int, generator: torch.Generator, device):
        self.n, self.a, self.g, self.device = n, a, generator, device
        self.mode = torch.arange(n, device=device) % len(ACTION_MODES)  # [N]
        self.redraw()

    def _signs(self) -> torch.Tensor:
        return torch.randint(0, 2, (self.n, self.a), generator=self.g, device=self.device).float() * 2 - 1

    def _periods(self) -> torch.Tensor:
        return torch.randint(1, 30, (self.n, self.a), generator=self.g, device=self.device)

    def redraw(self) -> None:
        """New signs and switching times (at every reset)."""
        self.fixed = self._signs()  # [N, A] saturated sign, also chatter's phase
        self.bang = self._signs()  # [N, A] bang-bang's current sign
        self.switch_in = self._periods()  # [N, A] steps until bang-bang's sign flips
        self.t = 0

    def __call__(self) -> torch.Tensor:
        self.t += 1
        uniform = torch.rand(self.n, self.a, generator=self.g, device=self.device) * 2 - 1
        self.switch_in -= 1
        flip = self.switch_in <= 0
        self.bang = torch.where(flip, -self.bang, self.bang)
        self.switch_in = torch.where(flip, self._periods(), self.switch_in)
        chatter = self.fixed if self.t % 2 else -self.fixed
        choices = torch.stack([uniform, self.bang, self.fixed, chatter])  # [modes, N, A]
        return choices[self.mode, torch.arange(self.n, device=self.device)]


def cycle_designs(cycle: int, n: int, corners: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Half the worlds get consecutive corners (all of them over a few cycles), half uniform draws."""
    k = n // 2
    index = (torch.arange(k) + cycle * k) % len(corners)
    uniform = torch.rand(n - k, corners.shape[1], generator=generator)
    return torch.cat([corners[index], uniform])


def run_cycle(env, tally: Tally, designs: torch.Tensor, actions: Actions, steps: int, check_every: int) -> None:
    """set_designs + reset, then `steps` control steps, read back every `check_every` steps."""
    t0 = time.perf_counter()
    env.set_designs(designs)
    obs = env.reset()
    actions.redraw()
    tally.cycles += 1
    tally.designs += env.num_worlds
    zero = torch.zeros((), dtype=torch.long, device=env.device)
    counts = {k: zero.clone() for k in ("obs", "rewards", "final_obs", "diverged", "episodes")}
    max_qvel = torch.zeros((), device=env.device)
    counts["obs"] += (~torch.isfinite(obs)).any(-1).sum()
    for t in range(1, steps + 1):
        obs, rewards, terminated, truncated, info = env.step(actions())
        counts["obs"] += (~torch.isfinite(obs)).any(-1).sum()
        counts["rewards"] += (~torch.isfinite(rewards)).any(-1).sum()
        counts["final_obs"] += (~torch.isfinite(info["final_obs"])).any(-1).sum()
        counts["diverged"] += info["diverged"].sum()
        counts["episodes"] += (terminated | truncated).sum()
        max_qvel = torch.maximum(max_qvel, torch.nan_to_num(env.qvel.abs(), nan=0.0, posinf=0.0).max())
        if t % check_every == 0 or t == steps:
            try:
                env.check_overflow()
            except RuntimeError as e:
                tally.overflows.append(f"{env.robot.name} cycle {tally.cycles} step {t}: {str(e).splitlines()[0]}")
                env.sim.overflow.zero_()  # sticky flags: count each event once
    tally.nonfinite_obs += int(counts["obs"])
    tally.nonfinite_rewards += int(counts["rewards"])
    tally.nonfinite_final_obs += int(counts["final_obs"])
    tally.diverged += int(counts["diverged"])
    tally.episodes += int(counts["episodes"])
    tally.max_abs_qvel = max(tally.max_abs_qvel, float(max_qvel))
    tally.env_steps += steps
    tally.world_steps += steps * env.num_worlds
    tally.seconds += time.perf_counter() - t0


def summary(tallies: dict[str, Tally], rss: dict[str, float], minutes_after_warmup: float) -> str:
    rows = ["| robot | cycles (set_designs + reset) | env steps | world steps | episodes ended | diverged worlds "
            "| non-finite obs / rewards / final obs | overflow | max abs qvel | world steps/s |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name, t in tallies.items():
        rate = t.world_steps / t.seconds if t.seconds else 0.0
        rows.append(f"| {name} | {t.cycles} | {t.env_steps:,} | {t.world_steps:,} | {t.episodes:,} | {t.diverged} | "
                    f"{t.nonfinite_obs} / {t.nonfinite_rewards} / {t.nonfinite_final_obs} | "
                    f"{len(t.overflows) or 'none'} | {t.max_abs_qvel:.3g} | {rate:,.0f} |")
    growth = rss["end"] - rss["warm"]
    rows.append("")
    rows.append(f"RSS: start {rss['start']:.0f} MiB, after the first cycle of each robot {rss['warm']:.0f} MiB, "
                f"end {rss['end']:.0f} MiB, max {rss['max']:.0f} MiB; growth after warm-up {growth:+.1f} MiB "
                f"({growth / max(minutes_after_warmup, 1e-9):+.2f} MiB/min over the {minutes_after_warmup:.1f} min "
                f"after warm-up)")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=20.0, help="how long to run (default 20)")
    parser.add_argument("--robots", default="cheetah,walker", help="comma-separated, alternated per cycle")
    parser.add_argument("--worlds", type=int, default=64, help="worlds per robot (default 64)")
    parser.add_argument("--reset-every", type=int, default=250, help="control steps per cycle (default 250)")
    parser.add_argument("--check-every", type=int, default=25, help="steps between overflow checks (default 25)")
    parser.add_argument("--device", default="cpu", help="cpu or cuda (default cpu)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the tallies and RSS to this file")
    args = parser.parse_args(argv)
    if args.minutes <= 0 or args.worlds < 2 or args.reset_every < 1 or args.check_every < 1:
        parser.error("--minutes must be > 0, --worlds >= 2, --reset-every and --check-every >= 1")
    robots = args.robots.split(",")
    torch.set_num_threads(1)
    rss_start = rss_mib()[0]
    envs = {name: mt.make_env(name, args.worlds, device=args.device, seed=args.seed) for name in robots}
    generator = torch.Generator().manual_seed(args.seed)
    action_gen = torch.Generator(device=args.device).manual_seed(args.seed + 1)
    actions = {name: Actions(args.worlds, env.action_dim, action_gen, env.device) for name, env in envs.items()}
    corners = {name: corner_designs(env.design_dim) for name, env in envs.items()}
    tallies = {name: Tally() for name in robots}
    print(f"soak: {args.minutes:g} min on {args.device}, {args.worlds} worlds per robot ({', '.join(robots)}, "
          f"alternating), set_designs + reset every {args.reset_every} steps, checks every {args.check_every} steps; "
          f"designs: corners of {{0,1}}^D and uniform; actions: {', '.join(ACTION_MODES)}", flush=True)
    t_start = time.perf_counter()
    deadline = t_start + 60 * args.minutes
    rss_warm = rss_max = 0.0
    t_warm = t_start
    last_print = t_start
    for cycle in itertools.count():
        name = robots[cycle % len(robots)]
        designs = cycle_designs(cycle // len(robots), args.worlds, corners[name], generator)
        run_cycle(envs[name], tallies[name], designs, actions[name], args.reset_every, args.check_every)
        current, peak = rss_mib()
        rss_max = max(rss_max, peak)
        now = time.perf_counter()
        if cycle == len(robots) - 1:
            rss_warm, t_warm = current, now  # every robot has run once: kernels loaded, buffers allocated
        if now - last_print > 30 or now >= deadline:
            t = tallies[name]
            print(f"[{(now - t_start) / 60:5.1f} min] cycle {cycle + 1}: {name} {t.world_steps:,} world steps, "
                  f"{t.diverged} diverged, {len(t.overflows)} overflows, RSS {current:.0f} MiB", flush=True)
            last_print = now
        if now >= deadline and cycle >= len(robots) - 1:
            break
    t_end = time.perf_counter()
    minutes = (t_end - t_start) / 60
    rss = {"start": rss_start, "warm": rss_warm, "end": rss_mib()[0], "max": rss_max}
    print()
    print(summary(tallies, rss, (t_end - t_warm) / 60))
    for t in tallies.values():
        for event in t.overflows:
            print(f"overflow: {event}")
    bad = sum(t.nonfinite_obs + t.nonfinite_rewards + t.nonfinite_final_obs + len(t.overflows)
              for t in tallies.values())
    print(f"result: {'FAIL' if bad else 'OK'} ({minutes:.1f} min)")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "minutes": minutes, "rss_mib": rss,
                                               "robots": {k: asdict(v) for k, v in tallies.items()}}, indent=2))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
