"""What a training run reports: a progress bar, TensorBoard scalars, the hyperparameters.

The first iteration compiles MuJoCo Warp's kernels where Warp's cache holds none yet (a machine's
first run: about a minute on a CPU) or loads them from it; a note says so, and the bar gives no
ETA until that iteration has ended, then restarts its clock.

TensorBoard tags: `charts/` (returns per objective, scalarised return, env steps/s,
collection and learning time), `losses/` (policy, value, entropy, KL, clip fraction,
gradient norm, explained variance per objective), `eval/` (our evaluation front's hypervolume
and spacing), `eval_mocha/` (MOCHA's evaluation front, the authors' training metric) and
`health/` (diverged worlds reset; the process's host and GPU memory, to show it stays flat over a
long run).

Under data-parallel training only rank 0's logger is enabled: it alone writes TensorBoard, the run
directory's config, history and system rows (`run_dir.py`) and the progress bar, from metrics
already combined over ranks.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from mocha_torch.files import writing
from mocha_torch.run_dir import RunDir
from mocha_torch.system import device_name, memory_gib, versions

FIRST_BAR = "{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [no ETA before the first iteration ends]"
"""The bar until the first iteration ends: that iteration compiles or loads the kernels, and an ETA
from its time would be hours off."""


def compile_note(robot: str, device) -> str | None:
    """What the first iteration does where Warp's cache holds no kernel for `device` yet (a machine's
    first run); None where it does, or where nothing in this process simulates with Warp."""
    from mocha_torch.sim.warp_runtime import kernel_cache

    cache = kernel_cache(device)
    if cache is None or cache[1]:
        return None
    folder, home = cache[0], Path.home()
    folder = f"~/{folder.relative_to(home)}" if folder.is_relative_to(home) else folder
    return (f"compiling MuJoCo Warp kernels for {robot} (first run on this machine, about a minute; cached in "
            f"{folder}, so later runs skip it)")


class TrainLogger:
    """Progress bar and TensorBoard writer of one run (created lazily, so tests can skip them).

    A disabled logger (ranks other than 0) writes and prints nothing. It is handed values: the
    iteration, the env steps and the metrics of each call, never the trainer.
    """

    def __init__(self, run_dir: RunDir, cfg, objective_names: tuple[str, ...], enabled: bool = True):
        self.run_dir, self.cfg, self.objective_names, self.enabled = run_dir, cfg, objective_names, enabled
        self.writer = self.bar = None
        self.device = None
        self.wall_s = 0.0  # training wall-clock, carried across resumes
        self._t_last = None
        self.last_return = float("nan")  # scalarised return of the latest finished episodes
        self.progress = cfg.progress  # a progress bar (off for all but the first of stacked seeds)
        self.announces: tuple[int, ...] = (cfg.seed,)  # the seeds its start-up line names (none for later stacked seeds)
        self.prefix = ""  # what its lines start with: "seed N " where seeds are stacked

    def start(self, iteration: int, env_steps: int, device, ranks: int, param_counts: dict[str, int]) -> None:
        """Open the writers of a run starting (or resuming) at `iteration`, on `ranks` processes."""
        if not self.enabled:
            return
        from torch.utils.tensorboard import SummaryWriter

        self.device = device

        self.run_dir.write_config(self.cfg.to_dict())
        # one row per start: a resumed run may move machines
        self.run_dir.append_system({"iteration": iteration, "device": device_name(device), "processes": ranks,
                                    **versions()})
        self.writer = SummaryWriter(str(self.run_dir.tensorboard), purge_step=env_steps or None)
        counts = param_counts
        rows = "\n".join(f"|{k}|{v}|" for k, v in self._flat(self.cfg.to_dict()).items())
        with self._tensorboard():
            self.writer.add_text("hyperparameters", f"|parameter|value|\n|-|-|\n{rows}\n|actor parameters|"
                                 f"{counts['actor']}|\n|critic parameters|{counts['critic']}|", env_steps)
        per_rank = self.cfg.designs // ranks
        split = f", over {ranks} processes of {per_rank} design{'s' * (per_rank > 1)} each" if ranks > 1 else ""
        S = len(self.announces)
        seeds = f"{S} seeds ({', '.join(map(str, self.announces))}) as one batch, {S} x " if S > 1 else ""
        if S:
            print(f"{self.cfg.arch} on {self.cfg.robot}: {seeds}{self.cfg.num_worlds} worlds "
                  f"(M={self.cfg.designs} designs x K={self.cfg.tradeoffs} trade-offs x C={self.cfg.trials} trials"
                  f"{split}), actor {counts['actor']:,} / critic {counts['critic']:,} parameters{' each' * (S > 1)}, "
                  f"device {self.cfg.device}", flush=True)
        if self.progress:
            note = compile_note(self.cfg.robot, device)
            if note:
                print(note, flush=True)
            self._open_bar(env_steps, "compiling kernels" if note else "first iteration")
        self._t_last = time.perf_counter()

    def _open_bar(self, env_steps: int, first: str | None = None) -> None:
        """The progress bar from `env_steps`; during the first iteration (`first`: what it does) one
        without an ETA, replaced by the full bar when that iteration ends."""
        from tqdm import tqdm

        self.bar = tqdm(total=self.cfg.iterations * self.cfg.steps_per_iteration, initial=env_steps, unit="step",
                        unit_scale=True, dynamic_ncols=True, desc=first, bar_format=first and FIRST_BAR,
                        leave=first is None)
        self._first_bar = first is not None

    @staticmethod
    def _flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            out.update(TrainLogger._flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
        return out

    def iteration(self, iteration: int, env_steps: int, out: dict[str, Any]) -> None:
        """The metrics `out` of the iteration that brought the run to `iteration` and `env_steps`."""
        if not self.enabled:
            return
        now = time.perf_counter()
        self.wall_s += now - self._t_last
        self._t_last = now
        step, n = env_steps, self.cfg.steps_per_iteration
        scalars = {
            "charts/scalarised_return": float(out["scalar_return"]),
            "charts/episodes": float(out["episodes"]),
            "charts/env_steps_per_s": n / (out["collect_s"] + out["learn_s"]),
            "charts/collect_s": out["collect_s"], "charts/learn_s": out["learn_s"],
            "charts/wall_s": self.wall_s,
            "health/diverged_worlds": float(out["diverged"]),
            **{f"health/{k}": v for k, v in memory_gib(self.device).items()},
        }
        for name, ret, per_step in zip(self.objective_names, out["episode_return"].tolist(),
                                       out["reward_per_step"].tolist()):
            scalars[f"charts/return_{name}"] = ret  # episodes that ended in this iteration
            scalars[f"charts/reward_per_step_{name}"] = per_step
        for key in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction", "grad_norm", "loss"):
            scalars[f"losses/{key}"] = float(out[key])
        for name, value in zip(self.objective_names, out["explained_variance"].tolist()):
            scalars[f"losses/explained_variance_{name}"] = value
        self._scalars({tag: value for tag, value in scalars.items() if value == value}, step)  # NaN: no episode ended
        if scalars["charts/scalarised_return"] == scalars["charts/scalarised_return"]:
            self.last_return = scalars["charts/scalarised_return"]
        self.run_dir.append_history({"iteration": iteration, "env_steps": step, **scalars})
        if self.bar is not None:
            if self._first_bar:  # its time held the kernels' compile or load: a new bar, timed from now
                self.bar.close()
                self._open_bar(step)
            else:
                self.bar.update(n)
            self.bar.set_postfix(ret=f"{self.last_return:.1f}",
                                 sps=f"{scalars['charts/env_steps_per_s']:.3g}", refresh=False)

    def evaluation(self, iteration: int, env_steps: int, result: dict[str, Any], kind: str = "eval") -> None:
        """An evaluation front's metrics under tag group `kind` (`eval` or `eval_mocha`)."""
        if not self.enabled:
            return
        step = env_steps
        self._scalars({f"{kind}/hypervolume": result["hypervolume"], f"{kind}/spacing": result["spacing"]}, step)
        self._scalars({f"{kind}/hypervolume_vs_wall_s": result["hypervolume"]}, int(self.wall_s))
        self.run_dir.append_history({"iteration": iteration, "env_steps": step,
                                     f"{kind}/hypervolume": result["hypervolume"], f"{kind}/spacing": result["spacing"],
                                     "charts/wall_s": self.wall_s})
        from tqdm import tqdm

        # above the first seed's bar, whichever seed writes
        tqdm.write(f"{self.prefix}iteration {iteration}: {kind} hypervolume {result['hypervolume']:.4g}, "
                   f"spacing {result['spacing']:.4g}")

    def _tensorboard(self):
        """Where a TensorBoard write fails (its thread raises at the next call), the error names the folder."""
        return writing(self.run_dir.tensorboard)

    def _scalars(self, scalars: dict[str, float], step: int) -> None:
        with self._tensorboard():
            for tag, value in scalars.items():
                self.writer.add_scalar(tag, value, step)

    def state_dict(self) -> dict[str, Any]:
        return {"wall_s": self.wall_s}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        wall_s = state["wall_s"]
        if isinstance(wall_s, bool) or not isinstance(wall_s, (int, float)) or not wall_s >= 0:
            raise ValueError(f"logger.wall_s is {type(wall_s).__name__} {wall_s!r:.40}, not a number of seconds")
        self.wall_s = float(wall_s)

    def close(self, interrupted: bool) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.close()
        if self.writer is not None:
            with self._tensorboard():
                self.writer.flush()
                self.writer.close()
        if self.run_dir.history_file.exists():
            from mocha_torch.plots import plot_history

            try:
                plot_history(self.run_dir, self.run_dir.curves)
            except ValueError as e:  # a damaged history.jsonl costs the curves, not the run
                print(f"warning: {self.run_dir.curves.name} not drawn: {e}", flush=True)
        state = "interrupted; resume with --resume" if interrupted else "finished"
        print(f"{state}: checkpoint in {self.run_dir.checkpoint}, curves in {self.run_dir.curves}, "
              f"TensorBoard: tensorboard --logdir {self.run_dir.path}", flush=True)
