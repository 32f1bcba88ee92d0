"""A tiny pure-torch environment with vector rewards, for fast algorithm tests.

A point on a line moving at `v = a`. Objectives per step: run `v (1 - v / (2 v_max(d)))`,
best at the design's top speed `v_max(d) = 0.3 + 0.6 d[0]`, and energy `1 - a^2`. At the run
corner the best action is `v_max(d)`, at the energy corner 0: the best action depends on
both the trade-off and the design (and no per-objective rescaling changes that).
Same interface as `mocha_torch.env.MochaEnv`.
"""

import torch

from mocha_torch.streams import seed_draws

SMALL_RECIPE = {"unrolls": 1, "warmup_epochs": 0, "mocha_eval_every": 0, "ppo.minibatch_mode": "contexts",
                "ppo.clip": 0.1, "ppo.value_coef": 0.5}
"""The recipe of the tests' tiny runs: one unroll per update, minibatches of whole contexts, no
warm-up and no MOCHA evaluation (the defaults are MOCHA's recipe, sized for a GPU)."""


class ToyEnv:
    objective_names = ("run", "energy")
    n_obj, design_dim, action_dim, obs_dim = 2, 2, 1, 2
    episode_length = 20

    def __init__(self, num_worlds: int, device="cpu", seed=0):
        """`seed`: one, or one per block of worlds (stacked seeds), as `MochaEnv` takes it."""
        self.num_worlds, self.device = num_worlds, torch.device(device)
        self.generators = [torch.Generator(device=self.device).manual_seed(s)
                           for s in ([seed] if isinstance(seed, int) else seed)]
        self.designs = torch.full((num_worlds, 2), 1 / 3)
        self.x = torch.zeros(num_worlds)
        self.v = torch.zeros(num_worlds)
        self.episode_step = torch.zeros(num_worlds, dtype=torch.long)

    def set_designs(self, designs):
        self.designs = torch.as_tensor(designs, dtype=torch.float32).clone()

    def observe(self):
        phase = self.episode_step.float() / self.episode_length
        return torch.stack([self.v, phase], -1)

    @property
    def reset_noise_shape(self):
        return (self.num_worlds,)

    def reset_noise(self, out=None):
        return seed_draws(torch.randn, self.generators, self.reset_noise_shape, self.device, out)

    def _reset(self, mask, noise=None):
        noise = 0.1 * (self.reset_noise() if noise is None else noise)
        self.x = torch.where(mask, 0.0, self.x)
        self.v = torch.where(mask, noise, self.v)
        self.episode_step = torch.where(mask, 0, self.episode_step)

    def reset(self):
        self._reset(torch.ones(self.num_worlds, dtype=torch.bool))
        return self.observe()

    def step(self, actions, reset_noise=None):
        a = actions[:, 0].clamp(-1, 1)
        self.v = a
        self.x = self.x + self.v
        v_max = 0.3 + 0.6 * self.designs[:, 0]
        rewards = torch.stack([self.v * (1 - self.v / (2 * v_max)), 1 - a.square()], -1)
        self.episode_step += 1
        truncated = self.episode_step >= self.episode_length
        terminated = torch.zeros_like(truncated)
        final_obs = self.observe()
        self._reset(truncated, reset_noise)
        diverged = torch.zeros_like(truncated)
        return self.observe(), rewards, terminated, truncated, {"final_obs": final_obs, "diverged": diverged}

    def check_overflow(self):
        pass

    def state_dict(self):
        return {"designs": self.designs.clone(), "x": self.x.clone(), "v": self.v.clone(),
                "episode_step": self.episode_step.clone(),
                "generators": [g.get_state() for g in self.generators]}

    def load_state_dict(self, state):
        self.designs, self.x, self.v = state["designs"].clone(), state["x"].clone(), state["v"].clone()
        self.episode_step = state["episode_step"].clone()
        for generator, saved in zip(self.generators, state["generators"], strict=True):
            generator.set_state(saved)
        return self.observe()


def fake_rollout(algo, contexts: torch.Tensor, T: int, obs_dim: int, action_dim: int, seed: int,
                 truncate: bool = False):
    """`T` steps of `algo` (an `MOPPO`) in a fake environment: obs follow the actions, rewards
    reward `a[:n_obj]`, a few random terminations and, with `truncate`, every third world
    truncated half-way; a reset draws a fresh obs. The obs are stored raw and as the policy
    normalised them, with the rollout's values. Returns the filled `RolloutStorage`."""
    import torch.nn.functional as F

    from mocha_torch.algorithm import RolloutStorage

    N, n_obj = algo.N, algo.n_obj
    g = torch.Generator().manual_seed(seed)
    storage = RolloutStorage(T, N, obs_dim, action_dim, n_obj, "cpu")
    algo.begin_rollout(contexts)
    obs = torch.randn(N, obs_dim, generator=g)
    for t in range(T):
        obs_n, action, u, log_prob = algo.act(obs)
        next_obs = 0.9 * obs + F.pad(action, (0, obs_dim - action_dim)) + 0.1 * torch.randn(N, obs_dim, generator=g)
        rewards = action[:, :n_obj] + 0.1 * torch.randn(N, n_obj, generator=g)
        terminated = torch.rand(N, generator=g) < 0.05
        truncated = (torch.arange(N) % 3 == 0) & (t == T // 2) & truncate
        storage.add(t, obs=obs_n, raw_obs=obs, final_obs=next_obs, u=u, log_prob=log_prob, values=algo.value(obs_n),
                    rewards=rewards, next_values=algo.value(algo.policy.normalize(next_obs)), terminated=terminated,
                    truncated=truncated, valid=torch.ones(N, dtype=torch.bool))
        obs = torch.where((terminated | truncated).unsqueeze(-1), torch.randn(N, obs_dim, generator=g), next_obs)
    return storage
