"""Fuzzing the Python API: `make_env`, `MochaEnv.set_designs` and `step`, `load_run(...).policy`
and the policy itself, with generated values of every kind (tensors of any shape, dtype and
device, arrays, lists, scalars, strings, None). Each call works or raises a ValueError or
TypeError that names the argument."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import event
from hypothesis import strategies as st

import mocha_torch as mt
from fuzzing import DEVICES, PATHS, assert_clear_exception, fuzz, scratch
from mocha_torch.env import SimConfig
from tiny_run import snapshot

ODD_OBJECTS = [None, "abc", "", b"\x00", {"a": 1}, object(), [], [[]], [None], ["0.5"]]
"""Values of no numeric kind at all."""
DTYPES = [torch.float32, torch.float64, torch.float16, torch.bfloat16, torch.int64, torch.uint8, torch.bool,
          torch.complex64]
FORMS = ["tensor", "numpy", "list", "meta", "grad", "transposed"]


def arrays(shape: tuple[int, ...], low: float, high: float) -> st.SearchStrategy:
    """A value for an argument of `shape` in [low, high]: half the time a valid float32 tensor,
    else one of `odd_arrays`."""
    valid = st.lists(st.floats(low, high, width=32), min_size=math.prod(shape), max_size=math.prod(shape))
    return st.one_of(valid.map(lambda v: torch.tensor(v).reshape(shape)), odd_arrays(shape, low, high))


@st.composite
def odd_arrays(draw, shape: tuple[int, ...], low: float, high: float):
    """A tensor of `shape` or another, of any dtype, device or container, with values at and past
    [low, high], NaN and inf; or no number at all."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.sampled_from(ODD_OBJECTS))
    shape = draw(st.one_of(st.just(shape), st.lists(st.integers(0, 7), max_size=3).map(tuple)))
    edges = [low, high, 0.0, -0.0, math.nextafter(low, -math.inf), math.nextafter(high, math.inf), math.nan, math.inf,
             -math.inf, 1e30]
    values = draw(st.lists(st.one_of(st.floats(low, high), st.sampled_from(edges)), min_size=math.prod(shape),
                           max_size=math.prod(shape)))
    tensor = torch.tensor(values, dtype=torch.float64).reshape(shape).to(draw(st.sampled_from(DTYPES)))
    form = draw(st.sampled_from(FORMS))
    if form == "numpy":
        return tensor.numpy() if tensor.dtype != torch.bfloat16 else tensor.float().numpy()
    if form == "list":
        return tensor.tolist()
    if form == "meta":
        return tensor.to("meta")
    if form == "grad" and tensor.is_floating_point():
        return tensor.requires_grad_()
    return tensor.mT if form == "transposed" and tensor.dim() >= 2 else tensor


def raises_clearly(call, *names: str):
    """Run `call()`; it works, or raises a clear ValueError or TypeError naming one of `names`."""
    try:
        result = call()
    except Exception as e:  # noqa: BLE001: any other exception fails the property
        event(f"refused: {type(e).__name__}")
        assert_clear_exception(e, names)
        return None
    event("works")
    return result


MAKE_ENV = {"robot": (st.sampled_from(["cheetah", "walker", "spider", "", "\udcff", "x.py:R", None, 3, b"cheetah",
                                       ["cheetah"], 2.5]), ("robot",)),
            "num_worlds": (st.one_of(st.integers(1, 2), st.sampled_from([0, -1, 2.5, True, None, "2", math.nan,
                                                                          2**31, 2**63, 2**64, np.int64(2)])),
                           ("num_worlds",)),
            "device": (st.one_of(DEVICES, st.sampled_from([None, 0, -1, torch.device("meta")])), ("device",)),
            "seed": (st.one_of(st.integers(-(2**70), 2**70), st.sampled_from([1.5, None, "0", math.nan, True])),
                     ("seed",)),
            "sim": (st.sampled_from([None, SimConfig(nconmax=-1), SimConfig(njmax=0), SimConfig(nconmax=2.5),
                                     SimConfig(nconmax=2**40), SimConfig(njmax="x"), "x"]),
                    ("sim", "nconmax", "njmax"))}
VALID = {"robot": "cheetah", "num_worlds": 2, "device": "cpu", "seed": 0, "sim": None}
MAKE_ENV_CALLS = st.sampled_from(list(MAKE_ENV)).flatmap(
    lambda name: MAKE_ENV[name][0].map(lambda value: (name, value)))


@pytest.fixture(scope="module")
def env():
    return mt.make_env("cheetah", num_worlds=2)


def check_make_env(call):
    name, value = call
    raises_clearly(lambda: mt.make_env(**(VALID | {name: value})), *MAKE_ENV[name][1])


def check_set_designs(env, designs):
    raises_clearly(lambda: env.set_designs(designs), "designs")


def check_step(env, call):
    actions, reset_noise = call
    raises_clearly(lambda: env.step(actions, reset_noise), "actions", "reset_noise")


def check_policy(tiny_run_dir, path, device, tradeoff, design, obs):
    with scratch(tiny_run_dir) as (tmp, _):
        before = snapshot(tmp / "run")
        run = raises_clearly(lambda: mt.load_run(path.replace("{run}", str(tmp / "run")).replace("{tmp}", str(tmp)),
                                                 device), "checkpoint", "device")
        policy = run and raises_clearly(lambda: run.policy(tradeoff, design), "trade-off", "design")
        if policy:
            raises_clearly(lambda: policy(obs), "obs")
        assert snapshot(tmp / "run") == before, "loading a run changed its files"


test_make_env, test_make_env_long = fuzz(20, 600, call=MAKE_ENV_CALLS)(check_make_env)
test_set_designs, test_set_designs_long = fuzz(20, 600, designs=arrays((2, 6), 0.0, 1.0))(check_set_designs)
STEP_CALLS = st.one_of(st.tuples(odd_arrays((2, 6), -1.0, 1.0), st.none()),
                       st.tuples(arrays((2, 6), -1.0, 1.0), odd_arrays((2, 6), 0.0, 1.0)))
"""Odd actions, or valid ones with odd reset noise drawn ahead."""
test_step, test_step_long = fuzz(20, 600, call=STEP_CALLS)(check_step)
test_policy, test_policy_long = fuzz(
    20, 600, path=st.one_of(st.just("{run}"), PATHS), device=st.one_of(st.none(), DEVICES),
    tradeoff=st.one_of(st.sampled_from([[1, 0, 0], [0.2, 0.3, 0.5], torch.full((3,), 1 / 3)]),
                       odd_arrays((3,), 0.0, 1.0)),
    design=arrays((6,), 0.0, 1.0), obs=arrays((4, 17), -10.0, 10.0))(check_policy)
