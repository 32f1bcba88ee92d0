"""benchmarks/profile_iteration.py's kernel summary of a Chrome trace, against a hand-computed trace."""

import json
import runpy

from scripts import BENCHMARKS

profile_iteration = runpy.run_path(str(BENCHMARKS / "profile_iteration.py"))  # its functions, main not run


def test_kernel_summary_counts_kinds_families_and_the_time_no_kernel_ran(tmp_path):
    kernels = [  # (start us, duration us, name)
        (0, 10, "sm90_xmma_gemm_f32f32_tf32f32_f32_nt_n_tilesize256x128x32_warpgroupsize1x1x1"),
        (5, 10, "void cutlass::Kernel2<cutlass_80_tensorop_s1688gemm_128x256_32x3_nn_align1>(Params)"),
        (20, 5, "triton_poi_fused_add_silu_0"),
        (30, 10, "_kinematics_branch_95f8028e_cuda_kernel_forward"),
        (44, 4, "sm80_xmma_gemm_f32f32_f32f32_f32_tn_n_tilesize64x64x8_stage3"),
        (50, 2, "ampere_sgemm_32x128_nn"),
        (52, 8, "void at::native::vectorized_elementwise_kernel<4, at::native::FillFunctor<float>>"),
    ]
    events = [{"cat": "kernel", "ts": ts, "dur": dur, "name": name} for ts, dur, name in kernels]
    events.append({"cat": "cpu_op", "ts": 0, "dur": 100, "name": "aten::mm"})  # not a kernel
    trace = tmp_path / "trace.json"
    trace.write_text(json.dumps({"traceEvents": events}))

    summary = profile_iteration["kernel_summary"](trace)

    # span 0..60 us; the kernels cover 0..15 (two overlapping), 20..25, 30..40, 44..48 and 50..60: 44 us
    assert summary["kernels"] == 7
    assert abs(summary["span_s"] - 60e-6) < 1e-12 and abs(summary["idle_s"] - 16e-6) < 1e-12
    seconds = {kind: round(v["seconds"] * 1e6, 6) for kind, v in summary["kinds"].items()}
    assert seconds == {"gemm": 26, "torch": 8, "triton": 5, "warp": 10}
    assert summary["kinds"]["gemm"]["count"] == 4
    families = {family: (v["count"], round(v["seconds"] * 1e6, 6)) for family, v in summary["gemm_families"].items()}
    assert families == {"sm90": (1, 10), "sm80_align1": (1, 10), "sm80": (1, 4), "other": (1, 2)}


def test_kernel_summary_of_a_trace_without_kernels_is_empty(tmp_path):
    trace = tmp_path / "trace.json"
    trace.write_text(json.dumps({"traceEvents": [{"cat": "cpu_op", "ts": 0, "dur": 5, "name": "aten::add"}]}))
    assert profile_iteration["kernel_summary"](trace) == {}
