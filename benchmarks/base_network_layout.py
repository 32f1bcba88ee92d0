"""How the generated base networks' layout changes one minibatch step's GPU time.

  python benchmarks/base_network_layout.py [--contexts 128] [--samples 1024] [--fp32] [--variants out_in,...] [--json FILE]

One PPO minibatch step's network work at the paper's sizes: a head generates the actor's and
the critic's base networks for ``--contexts`` contexts from an embedding, both run on
``--samples`` observations each, forward and backward, through ``torch.compile`` and captured in
a CUDA graph, as ``ppo.compile`` and ``ppo.cuda_graph`` run it. Variants:

- ``out_in``: the library's layout, each weight ``[out, in]`` and multiplied transposed, its
  bias added by ``baddbmm`` (the library's arithmetic before the eleventh session);
- ``in_out``: each weight generated as ``[in, out]``: its gradient lands in the head's layout;
- ``pad``: the first layer's input width and the last layer's output width zero-padded to a
  multiple of 8 inside the step, so that cuBLAS can use aligned kernels (the observation is 17
  wide, the critic's output 2); ``in_out_pad``: both;
- ``bias_after``: ``bmm`` and then the bias, added in the SiLU's kernel, instead of ``baddbmm``
  (whose broadcast bias is first copied into the whole output): ``functional.linear``, the
  library's arithmetic since; ``bias_after_pad``: and padded.

Prints each variant's median step time, its kernel time by kernel kind, and its largest
difference from the first variant (default ``out_in``) in the loss and in the head's gradient (same layout compared).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

import torch
import torch.nn.functional as F
from torch.profiler import ProfilerActivity, profile

from mocha_torch.networks.functional import layer_shapes, linear, mlp_param_count
from profile_iteration import kernel_summary

VARIANTS = {"out_in": (False, False, False), "in_out": (True, False, False), "pad": (False, True, False),
            "in_out_pad": (True, True, False), "bias_after": (False, False, True), "bias_after_pad": (False, True, True)}
"""Name: (weights generated ``[in, out]``, padded widths, bias added after the product)."""


def split(flat, shapes, in_out: bool):
    """Per layer ``(w [G, in, out], b [G, out])`` views of ``flat [G, n]`` in either layout."""
    sizes = [s for o, i in shapes for s in (o * i, o)]
    pieces = torch.split(flat, sizes, dim=-1)
    layers = []
    for k, (o, i) in enumerate(shapes):
        w = pieces[2 * k].unflatten(-1, (i, o) if in_out else (o, i))
        layers.append((w if in_out else w.mT, pieces[2 * k + 1]))
    return layers


def layer(x, w, b, bias_after: bool):
    """``x @ w + b`` for ``w [G, in, out]``: the library's ``linear``, or ``baddbmm`` as before it."""
    return linear(x, w.mT, b) if bias_after else torch.baddbmm(b.unsqueeze(-2), x, w)


def run_base(layers, x, pad: bool, bias_after: bool, dtype):
    """The base MLP (SiLU hidden layers in ``dtype``, float32 output), optionally padded."""
    (w0, b0), *rest = layers
    if pad and w0.shape[-2] % 8:
        extra = 8 - w0.shape[-2] % 8
        x, w0 = F.pad(x, (0, extra)), F.pad(w0, (0, 0, 0, extra))
    layers = [(w0, b0), *rest]
    *hidden, (w, b) = layers
    with torch.autocast("cuda", dtype=dtype, cache_enabled=False, enabled=dtype != torch.float32):
        for wh, bh in hidden:
            x = F.silu(layer(x, wh, bh, bias_after))
    out = w.shape[-1]
    if pad and out % 8:
        w, b = F.pad(w, (0, 8 - out % 8)), F.pad(b, (0, 8 - out % 8))
    return layer(x.float(), w, b, bias_after)[..., :out]


def out_in_rows(shapes, device):
    """``rows`` such that ``flat_in_out[rows]`` is ``flat_out_in``: row ``r`` of the ``out_in``
    layout is row ``rows[r]`` of the ``in_out`` one."""
    rows, start = [], 0
    for o, i in shapes:
        rows.append(start + torch.arange(o * i, device=device).view(i, o).T.flatten())
        rows.append(start + o * i + torch.arange(o, device=device))
        start += o * (i + 1)
    return torch.cat(rows)


def measure(variant: str, args, device) -> dict:
    torch.manual_seed(0)
    in_out, pad, bias_after = VARIANTS[variant]
    dtype = torch.float32 if args.fp32 else torch.bfloat16
    nets = {"actor": layer_shapes(17, (256, 256, 128), 12), "critic": layer_shapes(17, (256, 256, 128), 2)}
    heads = {k: torch.nn.Linear(128, mlp_param_count(s), device=device) for k, s in nets.items()}
    for k, head in heads.items():  # the same networks in either layout
        rows = out_in_rows(nets[k], device) if in_out else slice(None)
        for p in head.parameters():
            value = torch.randn(p.shape, device=device) * 0.01
            p.data[rows] = value
    emb = torch.randn(args.contexts, 128, device=device)
    obs = torch.randn(args.contexts, args.samples, 17, device=device)

    def loss_fn(emb, obs):
        return sum(run_base(split(heads[k](emb), s, in_out), obs, pad, bias_after, dtype).square().mean()
                   for k, s in nets.items())

    loss_fn = torch.compile(loss_fn, fullgraph=True)
    params = [p for h in heads.values() for p in h.parameters()]

    def step():
        for p in params:
            p.grad = None
        loss = loss_fn(emb, obs)
        loss.backward()
        return loss

    side = torch.cuda.Stream(device)
    side.wait_stream(torch.cuda.current_stream(device))
    with torch.cuda.stream(side):
        for _ in range(3):
            step()
    torch.cuda.current_stream(device).wait_stream(side)
    graph = torch.cuda.CUDAGraph()
    for p in params:
        p.grad = None
    with torch.cuda.graph(graph):
        loss = step()
    times = []
    for _ in range(args.repeats):
        start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
        start.record()
        graph.replay()
        end.record()
        torch.cuda.synchronize(device)
        times.append(start.elapsed_time(end) / 1e3)
    with profile(activities=[ProfilerActivity.CUDA]) as prof:
        graph.replay()
        torch.cuda.synchronize(device)
    with tempfile.TemporaryDirectory() as tmp:
        prof.export_chrome_trace(f"{tmp}/trace.json")
        kernels = kernel_summary(Path(tmp) / "trace.json")
    top = sorted(((e.self_device_time_total, e.key) for e in prof.key_averages()), reverse=True)[:6]
    actor_grad = heads["actor"].weight.grad
    return {"variant": variant, "step_s": statistics.median(times), "kernels": kernels,
            "top": [(k[:90], t / 1e3) for t, k in top], "loss": loss.item(),
            "actor_head_grad": actor_grad[out_in_rows(nets["actor"], device) if in_out else slice(None)].cpu()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--contexts", type=int, default=128, help="contexts per minibatch (the gpu preset: 512 / 4)")
    parser.add_argument("--samples", type=int, default=1024, help="samples per context (unroll 32 x 32 trials)")
    parser.add_argument("--fp32", action="store_true", help="float32 hidden layers instead of bf16")
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated, the first the reference")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    device = torch.device("cuda")
    torch.backends.cuda.matmul.allow_tf32 = True
    results = [measure(v, args, device) for v in args.variants.split(",")]
    base = results[0]
    for r in results:
        grad = r.pop("actor_head_grad")
        r["grad_max_diff"] = (grad - base.get("grad", grad)).abs().max().item() / grad.abs().max().item()
        base.setdefault("grad", grad)
        r["loss_rel_diff"] = abs(r["loss"] - base["loss"]) / abs(base["loss"])
    base.pop("grad")
    for r in results:
        kinds = " ".join(f"{k} {v['seconds'] * 1e3:.2f} ms/{v['count']}" for k, v in r["kernels"]["kinds"].items())
        print(f"{r['variant']:>10}: {r['step_s'] * 1e3:.3f} ms a step; kernels {kinds}; idle "
              f"{r['kernels']['idle_s'] * 1e3:.2f} ms; vs {results[0]['variant']}: loss {r['loss_rel_diff']:.1e}, "
              f"head grad {r['grad_max_diff']:.1e}")
        for name, ms in r["top"]:
            print(f"            {ms:7.3f} ms  {name}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
