"""A trained policy with the run directory it came from: all that the searches, the views and
`export` need of a run (a loaded run, `runner.Run`, is one, with its config and critic besides)."""

from __future__ import annotations

from dataclasses import dataclass

from envs.parametric import ParametricRobot
from mocha_torch.policy.context_policy import ContextPolicy
from mocha_torch.run_dir import RunDir


@dataclass
class TrainedPolicy:
    """`policy` (call it with a trade-off and a design for the policy of that context), the run
    directory `dir` it was trained in, and how far its training had gone."""

    dir: RunDir
    policy: ContextPolicy
    iteration: int
    env_steps: int

    @property
    def robot(self) -> ParametricRobot:
        """The robot the run trained (its run directory resolved it once)."""
        return self.dir.robot
