"""Pictures of the page's designs: each at its start pose, all from one distance, as PNG data: URLs."""

from __future__ import annotations

import base64
import io
from collections.abc import Callable

import mujoco
import numpy as np

from mocha_torch import render
from mocha_torch.explorer.data import data_url

WIDTH, HEIGHT = 320, 240


def _png(image: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(image).save(out, format="PNG")
    return out.getvalue()


def design_pictures(mjcfs: list[str], progress: Callable[[str], None] = print) -> list[str]:
    """One PNG data: URL per MJCF, as `render.design_stills` draws them (one camera distance for
    all, so sizes compare), reporting progress every few pictures. Raises `render.RenderSetupError`
    where no offscreen OpenGL backend works."""
    render.use_gl_backend()
    models = [render.scene_model(mjcf, WIDTH, HEIGHT) for mjcf in mjcfs]
    starts = [m.key("start").qpos for m in models]
    size = max(render.robot_size(m, q) for m, q in zip(models, starts))
    urls = []
    for i, (model, qpos) in enumerate(zip(models, starts)):
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        model.stat.extent = size  # as render's stills: the near clipping plane follows the robot, not the floor
        with mujoco.Renderer(model, HEIGHT, WIDTH) as renderer:
            renderer.update_scene(data, camera=render.tracking_camera(model, size))
            urls.append(data_url(_png(renderer.render()), "image/png"))
        if (i + 1) % 10 == 0 or i + 1 == len(models):
            progress(f"pictures: {i + 1}/{len(models)} designs rendered")
    return urls


def add_pictures(data: dict, cache: dict[str, str] | None = None, progress: Callable[[str], None] = print) -> None:
    """Fill `data['designs'][i]['picture']`, or say in `data['pictures_note']` why there are none.
    `cache` (MJCF data: URL -> picture) keeps pictures across builds of a served page."""
    cache = {} if cache is None else cache
    todo = [d for d in data["designs"] if d["pictured"] and d["mjcf"] not in cache]
    if todo:
        progress(f"pictures: rendering {len(todo)} designs ({WIDTH}x{HEIGHT})")
        mjcfs = [base64.b64decode(d["mjcf"].split(",", 1)[1]).decode() for d in todo]
        try:
            cache.update(zip((d["mjcf"] for d in todo), design_pictures(mjcfs, progress)))
        except render.RenderSetupError as e:
            data["pictures_note"] = f"No pictures: rendering is unavailable on the machine that built this page ({e})."
            progress(f"pictures: none ({e})")
            return
    for d in data["designs"]:
        d["picture"] = cache.get(d["mjcf"]) if d["pictured"] else None
