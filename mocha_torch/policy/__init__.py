"""The trained policy: `ContextPolicy` (the actor with its input statistics, `H(w, d)` of every
context: generate, act, the deterministic action), `Policy` (one context's deterministic policy)
and `TrainedPolicy` (a policy with its run directory, what the searches, views and export take)."""

from mocha_torch.policy.context_policy import ContextPolicy, Policy
from mocha_torch.policy.trained import TrainedPolicy

__all__ = ["ContextPolicy", "Policy", "TrainedPolicy"]
