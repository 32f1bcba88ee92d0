"""Tests of mocha_torch.networks: base networks, tanh-Gaussian, MDH and MDMLP."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from mocha_torch.networks import (
    HyperActor,
    HyperCritic,
    NetworkSizes,
    apply_base,
    build_actor_critic,
    build_mlp,
    distributions,
    hyper_param_count,
    param_count,
    select_contexts,
)
from mocha_torch.networks.functional import layer_shapes, linear, unflatten_base

OBS, ACT, N_OBJ, DESIGN = 5, 3, 2, 4
CTX = N_OBJ + DESIGN
SMALL = NetworkSizes(encoder_hidden=(32, 32), embedding_dim=8, base_hidden=(16, 16, 8))


def small_pair(arch: str = "mdh", head_init: str = "zero"):
    """Actor and critic at test sizes, reproducibly initialised."""
    torch.manual_seed(0)
    return build_actor_critic(arch, OBS, ACT, N_OBJ, DESIGN, dataclasses.replace(SMALL, head_init=head_init))


def contexts(g: int) -> torch.Tensor:
    """``g`` distinct contexts: a trade-off on the simplex and a design in [0, 1]."""
    w = torch.distributions.Dirichlet(torch.ones(N_OBJ)).sample((g,))
    return torch.cat([w, torch.rand(g, DESIGN)], dim=-1)


@pytest.mark.parametrize("head_init", ["zero", "random"])
def test_base_network_at_init_by_head_init_then_context_dependent_after_a_step(head_init: str) -> None:
    actor, critic = small_pair(head_init=head_init)
    ctx = contexts(4)
    obs = torch.randn(1, 7, OBS).expand(4, -1, -1)  # the same observations in every context

    loc, scale = actor.dist_params(actor.make_params(ctx), obs)
    values = critic.values(critic.make_params(ctx), obs)
    for out in (loc, scale, values):
        if head_init == "zero":  # W = 0: every context gets the base network b
            torch.testing.assert_close(out, out[:1].expand_as(out), rtol=0, atol=0)
        else:  # random W: every context its own base network from the start
            assert ((out[0] - out[1:]).abs().amax(dim=(1, 2)) > 1e-3).all()

    opt = torch.optim.SGD([*actor.parameters(), *critic.parameters()], lr=1e-2)
    target = ctx.sum(-1, keepdim=True).unsqueeze(1)  # [G, 1, 1], differs per context
    loss = ((loc - target) ** 2).mean() + ((values - target) ** 2).mean()
    loss.backward()
    opt.step()

    loc, _ = actor.dist_params(actor.make_params(ctx), obs)
    values = critic.values(critic.make_params(ctx), obs)
    for out in (loc, values):
        assert (out[0] - out[1:]).abs().amax() > 1e-6


def test_random_head_keeps_encoder_and_b_and_kaiming_scale() -> None:
    zero, _ = small_pair(head_init="zero")
    rand, _ = small_pair(head_init="random")
    torch.testing.assert_close(rand.head.bias, zero.head.bias, rtol=0, atol=0)
    for a, b in zip(rand.encoder.parameters(), zero.encoder.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    # The context-dependent part W f of each generated layer has the spread of that layer's
    # Kaiming weights times rms(f) (random_head_weight's docstring); loose: few rows per layer.
    ctx = contexts(64)
    f = rand.encoder(ctx).detach()
    shapes = layer_shapes(OBS, SMALL.base_hidden, 2 * ACT)
    varying = [w for w, _ in unflatten_base(f @ rand.head.weight.detach().T, shapes)]
    for i, (w, (_, fan_in)) in enumerate(zip(varying, shapes)):
        ratio = w.std() / (2**0.5 / fan_in**0.5 * f.square().mean().sqrt())  # He gain on every layer
        assert 0.7 < ratio < 1.3, f"layer {i}: std ratio {ratio:.2f}"


def test_unknown_head_init() -> None:
    with pytest.raises(ValueError, match="unknown head_init 'ones'; valid: zero, random"):
        NetworkSizes(head_init="ones")
    with pytest.raises(ValueError, match="unknown head_init 'Zero'"):
        HyperActor(OBS, ACT, CTX, head_init="Zero")


def sequential_from(params, g: int) -> nn.Sequential:
    """The ``nn.Sequential`` SiLU MLP holding context ``g``'s base-network weights."""
    shapes = [tuple(w.shape[1:]) for w, _ in params]
    net = build_mlp(shapes[0][1], tuple(out for out, _ in shapes[:-1]), shapes[-1][0], nn.SiLU)
    linears = [m for m in net if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for linear, (w, b) in zip(linears, params):
            linear.weight.copy_(w[g])
            linear.bias.copy_(b[g])
    return net


@pytest.mark.parametrize("g", [1, 3])
def test_functional_base_matches_sequential(g: int) -> None:
    torch.manual_seed(1)
    shapes = layer_shapes(OBS, (16, 16, 8), 6)
    params = [(torch.randn(g, o, i) / i**0.5, torch.randn(g, o)) for o, i in shapes]
    x = torch.randn(g, 10, OBS)
    out = apply_base(params, x)
    assert out.shape == (g, 10, 6)
    for k in range(g):
        torch.testing.assert_close(out[k], sequential_from(params, k)(x[k]))


@pytest.mark.parametrize("arch", ["mdh", "mlp"])
def test_bf16_hidden_layers_match_a_hand_cast_computation(arch: str) -> None:
    """``hidden_dtype=torch.bfloat16`` (``bf16`` training): the per-sample hidden layers run in
    bf16, as explicit casts compute them, and the output layer in float32."""
    actor = small_pair(arch)[0]
    actor.hidden_dtype = torch.bfloat16
    ctx, obs = contexts(3), torch.randn(3, 7, OBS)
    with torch.no_grad():
        if arch == "mdh":
            actor.head.weight.normal_(std=0.1)
        params = actor.make_params(ctx)
        out = actor(params, obs)
        bf = torch.bfloat16
        acting = actor.acting_params(ctx)  # cast once per rollout: bitwise autocast's per-call casts
        assert torch.equal(actor(acting, obs), out)
        if arch == "mdh":
            assert [w.dtype for w, _ in acting] == [bf] * (len(params) - 1) + [torch.float32]
        if arch == "mdh":
            x = obs.to(bf)
            for w, b in params[:-1]:
                x = F.silu(torch.bmm(x, w.to(bf).mT) + b.to(bf).unsqueeze(-2))
            weight, bias = params[-1]
            expected = torch.bmm(x.float(), weight.mT) + bias.unsqueeze(-2)
        else:
            x = torch.cat([obs, ctx.unsqueeze(1).expand(-1, 7, -1)], -1).to(bf)
            *hidden, last = [m for m in actor.net if isinstance(m, nn.Linear)]
            for linear in hidden:
                x = F.silu(F.linear(x, linear.weight.to(bf), linear.bias.to(bf)))
            expected = last(x.float())
        actor.hidden_dtype = torch.float32
        full = actor(params, obs)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, expected)
    assert (out - full).abs().max() > 1e-4  # bf16 did change the hidden layers
    torch.testing.assert_close(out, full, atol=0.05, rtol=0.05)


def test_generated_base_matches_sequential() -> None:
    actor, _ = small_pair()
    ctx, obs = contexts(3), torch.randn(3, 5, OBS)
    with torch.no_grad():  # make the contexts' networks differ
        actor.head.weight.normal_(std=0.1)
        params = actor.make_params(ctx)
        loc, _ = actor.dist_params(params, obs)
        for k in range(3):
            torch.testing.assert_close(loc[k], sequential_from(params, k)(obs[k])[:, :ACT])


def test_linear_is_each_contexts_own_layer_in_the_products_dtype() -> None:
    """``linear`` (``bmm`` then the bias) is ``F.linear`` per context; under bf16 autocast the
    float32 bias joins in bf16, so a hidden layer's output stays bf16 as ``baddbmm``'s did."""
    torch.manual_seed(3)
    x, w, b = torch.randn(4, 6, 5), torch.randn(4, 3, 5), torch.randn(4, 3)
    expected = torch.stack([F.linear(x[g], w[g], b[g]) for g in range(4)])
    torch.testing.assert_close(linear(x, w, b), expected)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = linear(x, w, b)
    assert y.dtype == torch.bfloat16
    torch.testing.assert_close(y.float(), expected, atol=0.1, rtol=0.02)
    assert not torch.equal(y.float(), expected)  # it did run in bf16


def test_tanh_gaussian_log_prob_entropy_and_mode() -> None:
    torch.manual_seed(2)
    # float64: the reference inverts tanh with atanh, which loses float32 precision for large |u|.
    out = torch.randn(4, 6, 2 * ACT, dtype=torch.float64)
    loc, scale = distributions.loc_scale(out)
    assert (scale > distributions.MIN_SCALE).all()
    u = distributions.sample(loc, scale)
    reference = TransformedDistribution(Normal(loc, scale), TanhTransform())
    expected = reference.log_prob(torch.tanh(u)).sum(-1)
    torch.testing.assert_close(distributions.log_prob(loc, scale, u), expected)

    normal_entropy = Normal(loc, scale).entropy().sum(-1)
    jacobian = torch.log1p(-torch.tanh(u) ** 2).sum(-1)
    torch.testing.assert_close(distributions.entropy(scale, u), normal_entropy + jacobian)
    torch.testing.assert_close(distributions.mode(loc), torch.tanh(loc))


def test_log_prob_finite_for_saturated_samples() -> None:
    loc, scale = torch.zeros(1, ACT), torch.ones(1, ACT)
    u = torch.tensor([[30.0, -30.0, 0.0]])
    assert torch.isfinite(distributions.log_prob(loc, scale, u)).all()


@pytest.mark.parametrize("arch", ["mdh", "mlp"])
def test_interface_shapes_and_select_contexts(arch: str) -> None:
    actor, critic = small_pair(arch)
    ctx, obs = contexts(5), torch.randn(5, 7, OBS)
    params, q = actor.make_params(ctx), critic.make_params(ctx)
    loc, scale = actor.dist_params(params, obs)
    values = critic.values(q, obs)
    assert loc.shape == scale.shape == (5, 7, ACT)
    assert values.shape == (5, 7, N_OBJ)

    idx = torch.tensor([3, 0])
    sub_loc, _ = actor.dist_params(select_contexts(params, idx), obs[idx])
    torch.testing.assert_close(sub_loc, loc[idx])
    torch.testing.assert_close(critic.values(select_contexts(q, idx), obs[idx]), values[idx])


@pytest.mark.parametrize("arch", ["mdh", "mlp"])
def test_bad_widths_raise_value_error(arch: str) -> None:
    actor, critic = small_pair(arch)
    with pytest.raises(ValueError, match=f"context width: expected {CTX}, got {CTX + 1}"):
        actor.make_params(torch.zeros(2, CTX + 1))
    params, q = actor.make_params(contexts(2)), critic.make_params(contexts(2))
    with pytest.raises(ValueError, match=f"obs width: expected {OBS}, got {OBS - 1}"):
        actor.dist_params(params, torch.zeros(2, 3, OBS - 1))
    with pytest.raises(ValueError, match=f"obs width: expected {OBS}, got {OBS + 2}"):
        critic.values(q, torch.zeros(2, 3, OBS + 2))
    with pytest.raises(ValueError, match=r"expected shape \[2, B, width\]"):
        actor.dist_params(params, torch.zeros(3, 3, OBS))


def test_unknown_architecture() -> None:
    with pytest.raises(ValueError, match="'transformer'.*mdh, mlp"):
        build_actor_critic("transformer", OBS, ACT, N_OBJ, DESIGN, SMALL)


@pytest.mark.parametrize("n_obj", [3, 2], ids=["cheetah", "walker"])
def test_paper_sizes_parameter_counts(n_obj: int) -> None:
    obs_dim, action_dim, design_dim = 17, 6, 6
    sizes = NetworkSizes()
    mdh_actor, mdh_critic = build_actor_critic("mdh", obs_dim, action_dim, n_obj, design_dim, sizes)
    mlp_actor, mlp_critic = build_actor_critic("mlp", obs_dim, action_dim, n_obj, design_dim, sizes)
    assert isinstance(mdh_actor, HyperActor) and isinstance(mdh_critic, HyperCritic)

    hyper = dict(encoder_hidden=sizes.encoder_hidden, embedding_dim=sizes.embedding_dim, base_hidden=sizes.base_hidden)
    ctx_dim = n_obj + design_dim
    assert param_count(mdh_actor) == hyper_param_count(obs_dim, 2 * action_dim, ctx_dim, **hyper)
    assert param_count(mdh_critic) == hyper_param_count(obs_dim, n_obj, ctx_dim, **hyper)
    # The authors' hand-set MDMLP widths: 29,240,108 parameters cheetah, 29,231,950 walker (their configs).
    assert [m.out_features for m in mlp_actor.net if isinstance(m, nn.Linear)][:-1] == [2751, 2686, 2655]
    assert param_count(mlp_actor) + param_count(mlp_critic) == {3: 29_240_108, 2: 29_231_950}[n_obj]
    matched = build_actor_critic("mlp", obs_dim, action_dim, n_obj, design_dim, dataclasses.replace(sizes, mlp_widths=()))
    for mlp, mdh in ((*matched, mdh_actor, mdh_critic)[0::2], (*matched, mdh_actor, mdh_critic)[1::2]):
        assert abs(param_count(mlp) / param_count(mdh) - 1) < 1e-3  # solved to match its MDH network
        widths = [m.out_features for m in mlp.net if isinstance(m, nn.Linear)][:-1]
        assert len(widths) == sizes.mlp_hidden_layers and len(set(widths)) == 1


def weight_stats(layer: nn.Linear) -> tuple[float, float]:
    """``(variance * fan_in, max |w| * sqrt(fan_in))`` of a layer's weights."""
    w, fan_in = layer.weight.detach().double(), layer.in_features
    return (w.var() * fan_in).item(), (w.abs().max() * fan_in**0.5).item()


@pytest.mark.parametrize("init, variance, bound", [("lecun_normal", 1.0, 2 / 0.87962566103423978),
                                                   ("lecun_uniform", 1.0, 3**0.5), ("he", 2.0, 6**0.5)])
def test_layer_initialisers_have_their_variance_and_bounds(init: str, variance: float, bound: float) -> None:
    """flax's ``lecun_normal`` (a normal truncated at two of its standard deviations, rescaled to
    variance ``1 / fan_in``), Brax's ``lecun_uniform`` (bound ``sqrt(3 / fan_in)``) and He-uniform
    (variance ``2 / fan_in`` on a hidden layer), each with zero biases."""
    torch.manual_seed(0)
    net = build_mlp(300, (2000,), 1, nn.SiLU, init=init)
    hidden = net[0]
    var, top = weight_stats(hidden)
    assert abs(var - variance) < 0.02 * variance  # 600k draws: the sample variance is within 0.5%
    assert top <= bound * (1 + 1e-6) and top > 0.99 * bound  # the bound holds and is reached
    assert torch.equal(hidden.bias, torch.zeros_like(hidden.bias))
    if init == "lecun_normal":  # a truncated normal, not a uniform of the same variance
        z = hidden.weight.detach().double().flatten() * 300**0.5 / (1 / 0.87962566103423978)
        assert abs((z.abs() < 1).double().mean().item() - 0.7152) < 0.005  # P(|x| < 1 | |x| < 2), x ~ N(0, 1)


@pytest.mark.parametrize("init, encoder, mlp", [("lecun", (1.0, 2 / 0.87962566103423978), (1.0, 3**0.5)),
                                               ("he", (2.0, 6**0.5), (2.0, 6**0.5))])
def test_network_init_sets_the_encoders_and_the_mdmlp(init: str, encoder, mlp) -> None:
    """``network.init``: lecun gives the MDH encoders flax's truncated normal and the MDMLP Brax's
    uniform (MOCHA's), he gives both He-uniform; the base networks ``b`` are He-uniform either way."""
    torch.manual_seed(0)
    sizes = NetworkSizes(encoder_hidden=(512, 512), embedding_dim=64, base_hidden=(64, 64), mlp_widths=(1024, 1024),
                         init=init)
    actor, _ = build_actor_critic("mdh", 17, 6, 3, 6, sizes)
    var, top = weight_stats(actor.encoder[2])  # the second hidden layer: 512 x 512
    assert abs(var - encoder[0]) < 0.03 * encoder[0] and top <= encoder[1] * (1 + 1e-6)
    mlp_actor, _ = build_actor_critic("mlp", 17, 6, 3, 6, sizes)
    var, top = weight_stats(mlp_actor.net[2])  # 1024 x 1024
    assert abs(var - mlp[0]) < 0.03 * mlp[0] and top <= mlp[1] * (1 + 1e-6)
    base = actor.head.bias.detach()[: 64 * 17].view(64, 17)  # b's first layer: He-uniform, bound sqrt(6 / 17)
    assert base.abs().max() <= (6 / 17) ** 0.5 and base.var() * 17 > 1.5


def test_mdh_on_d_w_with_permuted_first_layer_computes_what_ours_does_on_w_d() -> None:
    """MOCHA's context is ``[d, w]``, ours ``[w, d]``: an encoder on ``[d, w]`` whose first-layer
    columns are ours permuted gives exactly our outputs, so the order changes nothing but which
    random draw lands on which input."""
    actor, _ = small_pair()
    ctx = contexts(5)
    theirs = copy.deepcopy(actor.encoder)
    with torch.no_grad():
        theirs[0].weight.copy_(torch.cat([actor.encoder[0].weight[:, N_OBJ:], actor.encoder[0].weight[:, :N_OBJ]], 1))
    d_w = torch.cat([ctx[:, N_OBJ:], ctx[:, :N_OBJ]], 1)
    torch.testing.assert_close(theirs(d_w), actor.encoder(ctx), rtol=0, atol=1e-6)


def test_mdmlp_normalises_its_context_with_its_own_statistics() -> None:
    """``normalizer.mlp_context``: each MDMLP network's ``make_params`` is the context normalised by
    the running statistics it keeps (in its state_dict); without it the context enters raw."""
    from mocha_torch.networks.normalizer import NormalizerConfig

    torch.manual_seed(0)
    sizes = dataclasses.replace(SMALL, mlp_widths=())
    actor, critic = build_actor_critic("mlp", OBS, ACT, N_OBJ, DESIGN, sizes)
    ctx = contexts(6)
    for net in (actor, critic):
        net.context_norm.update(ctx.double())
        mean, std = ctx.double().mean(0), ctx.double().std(0, unbiased=False)
        torch.testing.assert_close(net.make_params(ctx), ((ctx - mean) / std).float())
        assert {"context_norm.mean", "context_norm.var", "context_norm.count"} <= set(net.state_dict())
    raw, _ = build_actor_critic("mlp", OBS, ACT, N_OBJ, DESIGN, sizes, normalizer=NormalizerConfig(mlp_context=False))
    assert raw.context_norm is None and torch.equal(raw.make_params(ctx), ctx)
