"""Fuzzing `mocha-torch evaluate`, `export`, `export-design`, `render`, `gallery` and `explore`:
generated options, paths and robot names on a copy of a tiny searched run. Valid values are cheap
(a few control steps, frames of 8 to 32 pixels, a bundle of the tiny run's policy), so a command
that passes every check runs for real; `explore --serve` stops where it would start serving
(`Accepted`)."""

from __future__ import annotations

import dataclasses

from hypothesis import strategies as st

import mocha_torch.explorer
from fuzzing import (DEVICES, ROBOT_FILES, ROBOTS, accept, commands, fuzz, number_texts, one, option, paths,
                     positional, run_command, scratch, small_ints, vectors)
from tiny_run import D6, W3

DESIGNS = vectors(st.sampled_from([D6, "0,0,0,0,0,0", "1,1,1,1,1,1", "0.1,0.9,0.5,0.2,0.7,0.4"]))
TRADEOFFS = vectors(st.sampled_from([W3, "1,0,0", "0,0,1", "0.3333333,0.3333333,0.3333334"]))

RUN = positional("{run}", "checkpoint", "RUN_DIR")
EVALUATE = commands(["evaluate"], [
    option("--design", one(DESIGNS), "design"), option("--tradeoff", one(TRADEOFFS), "trade-off"),
    option("--trials", one(number_texts(small_ints(1, 2)))), option("--steps", one(number_texts(small_ints(1, 3)))),
    option("--seed", one(number_texts(small_ints(0, 3)))), option("--device", one(DEVICES), "device"),
], RUN, then=["--design", D6, "--tradeoff", W3, "--trials", "1", "--steps", "2"])
FROM_SET = option("--from-set", paths("{run}/pareto/front.json", "{run}/pareto/summary.json", "{run}/pareto/front.csv"))
BUNDLE = commands(["export"], [
    option("--design", one(DESIGNS), "design"), option("--tradeoff", one(TRADEOFFS), "trade-off"), FROM_SET,
    option("--index", one(number_texts(small_ints(0, 3)))),
    option("-o", paths("{tmp}/b", "{tmp}/b/c", "{run}/bundle", "{tmp}/\udcff"), "--output", "bundle"),
    option("--trials", one(number_texts(small_ints(1, 2)))), option("--steps", one(number_texts(small_ints(1, 3)))),
    option("--seed", one(number_texts(small_ints(0, 3)))), option("--device", one(DEVICES), "device"),
], RUN, then=["--design", D6, "--tradeoff", W3, "--trials", "1", "--steps", "2", "-o", "{tmp}/b"])
EXPORT = st.tuples(commands(["export-design"], [
    option("--design", one(DESIGNS), "design"), option("-o", paths("{tmp}/x.xml", "-", "{tmp}/\udcff.xml"), "--output"),
], one(ROBOTS).map(lambda robot: (robot, ("robot", "design"))), then=["--design", D6, "-o", "{tmp}/x.xml"]),
    ROBOT_FILES).map(
    lambda t: dataclasses.replace(t[0], files=(("{tmp}/robot.py", t[1]),)))
FRAME = one(number_texts(small_ints(8, 32)))
RENDER = commands(["render"], [
    option("--design", one(DESIGNS), "design"), option("--tradeoff", one(TRADEOFFS), "trade-off"),
    FROM_SET, option("--index", one(number_texts(small_ints(0, 3)))), option("--trajectory", paths(), "trajectory"),
    option("--save-trajectory", paths("{tmp}/t.npz", "{run}/t.npz")), option("--no-video", st.just([])),
    option("-o", paths("{tmp}/v.gif", "{tmp}/v.mp4", "{tmp}/v.GIF", "{tmp}/v.avi", "{tmp}/\udcff.gif"), "--output",
           "video"),
    option("--steps", one(number_texts(small_ints(1, 3)))), option("--seed", one(number_texts(small_ints(0, 3)))),
    option("--width", FRAME), option("--height", FRAME), option("--fps", one(number_texts(small_ints(1, 60)))),
    option("--camera", one(st.one_of(st.sampled_from(["side", "track", "", "\udcff"]), st.text(max_size=8))), "camera"),
    option("--device", one(DEVICES), "device"),
], RUN, then=["--design", D6, "--tradeoff", W3, "--steps", "2", "-o", "{tmp}/v.gif", "--width", "16", "--height", "16"])
GALLERY = commands(["gallery"], [
    option("-o", paths("{tmp}/g.png", "{tmp}/g.PNG", "{tmp}/g.jpg", "{tmp}/\udcff.png"), "--output"),
    option("--max", one(number_texts(small_ints(1, 3)))), option("--columns", one(number_texts(small_ints(1, 3)))),
    option("--width", FRAME), option("--height", FRAME),
], positional("{run}/pareto/front.json", "set"), then=["-o", "{tmp}/g.png", "--width", "16", "--height", "16"])
EXPLORE = commands(["explore"], [
    option("-o", paths("{tmp}/e.html", "{run}/e.html", "{tmp}/\udcff.html"), "--output"),
    option("--serve", st.just([]), "serve"), option("--port", one(number_texts(st.sampled_from(["0", "8000"])))),
], positional("{run}", "run"), then=["--no-pictures"])


def check_command(tiny_searched_run_dir, command):
    with scratch(tiny_searched_run_dir) as (tmp, patch):
        patch.setattr(mocha_torch.explorer, "serve", accept)  # explore --serve would serve until stopped
        run_command(command, tmp)


test_evaluate, test_evaluate_long = fuzz(15, 500, command=EVALUATE)(check_command)
test_export, test_export_long = fuzz(8, 300, command=BUNDLE)(check_command)
test_export_design, test_export_design_long = fuzz(15, 400, command=EXPORT)(check_command)
test_render, test_render_long = fuzz(15, 500, command=RENDER)(check_command)
test_gallery, test_gallery_long = fuzz(8, 300, command=GALLERY)(check_command)
test_explore, test_explore_long = fuzz(10, 300, command=EXPLORE)(check_command)
