"""The commands that look at a run or a design: `evaluate`, `render`, `gallery`, `explore`."""

from __future__ import annotations

from pathlib import Path

from mocha_torch.checks import check_count
from mocha_torch.cli.inputs import DEVICE_HELP, check_device, check_output_file, device_note, parse_vector
from mocha_torch.cli.rollouts import add_pair_options, add_rollout_options, check_rollout_options, run_and_pair
from mocha_torch.files import write_text


def add_view_parsers(sub) -> None:
    evaluate = sub.add_parser("evaluate", help="vector return of one design and trade-off, with its standard error")
    evaluate.add_argument("run_dir")
    evaluate.add_argument("--design", required=True, help="comma-separated design in [0,1]^design_dim")
    evaluate.add_argument("--tradeoff", required=True, help="comma-separated trade-off on the simplex")
    add_rollout_options(evaluate)

    video = sub.add_parser("render", help="video (.mp4 or .gif) of a rollout of one design and trade-off",
                           description="Roll out the deterministic policy H(w, d) of a trained run and render it "
                                       "with MuJoCo's offscreen renderer. The rollout can be saved with "
                                       "--save-trajectory (small) and rendered elsewhere with --trajectory.")
    video.add_argument("run_dir", nargs="?", help="the trained run (not with --trajectory)")
    add_pair_options(video)
    video.add_argument("--trajectory", metavar="FILE", help="render a rollout saved with --save-trajectory; no run needed")
    video.add_argument("--save-trajectory", metavar="FILE", help="save the rollout (.npz: qpos per step, the MJCF)")
    video.add_argument("--no-video", action="store_true", help="only save the rollout (with --save-trajectory)")
    video.add_argument("-o", "--output", help="video file: .mp4 (needs imageio-ffmpeg) or .gif")
    video.add_argument("--steps", type=int, help="at most this many control steps (default: the whole episode)")
    video.add_argument("--seed", type=int, default=0, help="reset-noise seed, as evaluate's (default 0)")
    video.add_argument("--width", type=int, default=640, help="frame width in pixels (default 640)")
    video.add_argument("--height", type=int, default=480, help="frame height in pixels (default 480)")
    video.add_argument("--fps", type=float, default=30.0, help="frames per second of simulated time (default 30)")
    video.add_argument("--camera", help="a camera of the model (side); default: a camera that tracks the torso")
    video.add_argument("--device", help=DEVICE_HELP)

    gallery = sub.add_parser("gallery", help="picture of the designs of a saved set side by side (.png)",
                             description="Render the distinct designs of a Design Pareto front or of the generalist "
                                         "and specialists at their start pose, all from one distance, in one PNG.")
    gallery.add_argument("set_file", help="RUN_DIR/pareto/front.json or RUN_DIR/generalist/generalist.json")
    gallery.add_argument("-o", "--output", required=True, help="the picture (.png)")
    gallery.add_argument("--max", type=int, default=12, help="at most this many designs, evenly spaced along a "
                                                             "front (default 12)")
    gallery.add_argument("--columns", type=int, default=4, help="pictures per row (default 4)")
    gallery.add_argument("--width", type=int, default=320, help="width of each picture in pixels (default 320)")
    gallery.add_argument("--height", type=int, default=240, help="height of each picture in pixels (default 240)")

    explore = sub.add_parser("explore", help="interactive Pareto front of a searched run (one offline HTML page)",
                             description="Write one self-contained HTML page (plotly.js and the data inlined; it "
                                         "opens offline) of a run's Design Pareto front: linked 3-D/2-D front, "
                                         "parallel coordinates and table, each design's picture and MJCF, the "
                                         "generalist's fronts and the training curves. Needs mocha-torch pareto "
                                         "RUN_DIR first.")
    explore.add_argument("run_dir")
    explore.add_argument("-o", "--output", help="the page (default RUN_DIR/explorer.html)")
    explore.add_argument("--serve", action="store_true", help="serve the page on 127.0.0.1 instead, rebuilt on "
                                                              "each request; Ctrl-C stops")
    explore.add_argument("--port", type=int, default=8000, help="port of --serve (default 8000; 0: any free port)")
    explore.add_argument("--no-pictures", action="store_true", help="leave out the pictures of the designs "
                                                                    "(rendering needs EGL or OSMesa)")


def cmd_evaluate(args) -> None:
    from mocha_torch.evaluation import pair_returns
    from mocha_torch.runner.run import load_run

    design, tradeoff = parse_vector(args.design, "design"), parse_vector(args.tradeoff, "tradeoff")
    check_rollout_options(args)
    check_device(args.device)
    run = load_run(args.run_dir, device=args.device)
    print(device_note(run.policy.device), flush=True)
    mean, sem = pair_returns(run, tradeoff, design, args.trials, args.seed, args.steps)
    for name, m, e in zip(run.robot.objective_names, mean, sem):
        print(f"{name:>8}: {m:10.2f} +- {e:.2f} (standard error over {args.trials} rollouts)")


def _render_rollout(args):
    """The rollout `render RUN_DIR` asks for: design and trade-off from the options or a saved set."""
    from mocha_torch.render.trajectory import rollout_trajectory

    if args.run_dir is None:
        raise SystemExit("error: give RUN_DIR (a trained run) or --trajectory FILE (a saved rollout)")
    if args.steps is not None:
        check_count("--steps", args.steps)
    check_count("--seed", args.seed, 0)
    run, tradeoff, design = run_and_pair(args)
    traj = rollout_trajectory(run, tradeoff, design, args.steps, args.seed)
    returns = ", ".join(f"{n} {r:.1f}" for n, r in zip(run.robot.objective_names, traj.returns))
    print(f"rolled out {len(traj.rewards)} steps of {traj.robot}: return {returns}")
    return traj


def cmd_render(args) -> None:
    from mocha_torch.render import RenderSetupError
    from mocha_torch.render.frames import check_camera, render_trajectory
    from mocha_torch.render.trajectory import Trajectory
    from mocha_torch.render.video import check_video_options, write_video

    if args.no_video and (args.output or not args.save_trajectory):
        raise SystemExit("error: --no-video only saves the rollout: give --save-trajectory FILE, and no -o")
    if not args.no_video and not args.output:
        raise SystemExit("error: give -o out.mp4 (or .gif), or --no-video with --save-trajectory FILE")
    given = {"RUN_DIR": args.run_dir, "--design": args.design, "--tradeoff": args.tradeoff,
             "--from-set": args.from_set, "--index": args.index, "--save-trajectory": args.save_trajectory}
    if args.trajectory and any(v is not None for v in given.values()):
        raise SystemExit(f"error: --trajectory renders a saved rollout; leave out "
                         f"{', '.join(k for k, v in given.items() if v is not None)}")
    try:
        if args.output:  # checked before the rollout, which may take a while
            check_video_options(args.width, args.height, args.fps, args.output)
            check_output_file(args.output, "-o")
        if args.save_trajectory:
            check_output_file(args.save_trajectory, "--save-trajectory")
        traj = Trajectory.load(args.trajectory) if args.trajectory else _render_rollout(args)
        if args.output:  # before anything is written
            check_camera(traj.mjcf, traj.robot, args.camera)
        if args.save_trajectory:
            traj.save(args.save_trajectory)
            print(f"wrote {args.save_trajectory}")
        if args.output:
            frames = render_trajectory(traj, args.width, args.height, args.camera, args.fps)
            write_video(frames, args.output, args.fps)
            print(f"wrote {args.output}: {len(frames)} frames, {len(frames) / args.fps:.1f} s")
    except RenderSetupError as e:
        raise SystemExit(f"error: {e}") from None


def cmd_gallery(args) -> None:
    from envs.builder import design_mjcf
    from mocha_torch.plots import plot_gallery
    from mocha_torch.render import RenderSetupError
    from mocha_torch.render.design_sets import gallery_entries
    from mocha_torch.render.frames import design_stills

    for name in ("max", "columns"):
        check_count(f"--{name}", getattr(args, name))
    if Path(args.output).suffix.lower() != ".png":
        raise SystemExit(f"error: the gallery is a picture: name it .png, not -o {args.output!r}")
    check_output_file(args.output, "-o")
    robot, chosen = gallery_entries(args.set_file, args.max)
    try:
        images = list(design_stills([design_mjcf(robot, d) for d, _ in chosen], args.width, args.height))
    except RenderSetupError as e:
        raise SystemExit(f"error: {e}") from None
    plot_gallery(images, [label for _, label in chosen], args.output, args.columns,
                 title=f"{robot.name}: {len(chosen)} designs of {Path(args.set_file).name}, at one scale")
    print(f"wrote {args.output}: {len(chosen)} designs")


def cmd_explore(args) -> None:
    import time

    from mocha_torch.explorer import NoSearchError, build_page, serve
    from mocha_torch.run_dir import RunDir

    if not 0 <= args.port < 65536:
        raise SystemExit(f"error: --port must be in 0..65535 (0: any free port), got {args.port}")
    try:
        if args.serve:
            build_page(args.run_dir, pictures=False)  # refuses an unsearched run before serving anything
            try:
                serve(args.run_dir, args.port, pictures=not args.no_pictures)
            except OSError as e:
                raise SystemExit(f"error: cannot serve on 127.0.0.1:{args.port} ({e.strerror or e}); "
                                 f"choose another --port") from None
            return
        output = Path(args.output or RunDir(args.run_dir).explorer_page)
        start = time.perf_counter()
        page = build_page(args.run_dir, pictures=not args.no_pictures)
    except (NoSearchError, RuntimeError) as e:
        raise SystemExit(f"error: {e}") from None
    check_output_file(output, "-o")
    write_text(output, page)
    print(f"wrote {output} ({len(page) / 1e6:.1f} MB, {time.perf_counter() - start:.1f} s); open it in a browser")

