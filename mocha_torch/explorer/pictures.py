"""Pictures of the page's designs: each at its start pose, all from one distance, as PNG data: URLs."""

from __future__ import annotations

import base64
import io
from collections.abc import Callable

import numpy as np

from mocha_torch.explorer.data import data_url
from mocha_torch.render import RenderSetupError
from mocha_torch.render.frames import design_stills

WIDTH, HEIGHT = 320, 240


def _png(image: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(image).save(out, format="PNG")
    return out.getvalue()


def design_pictures(mjcfs: list[str], progress: Callable[[str], None] = print) -> list[str]:
    """One PNG data: URL per MJCF, as `design_stills` draws them (one camera distance for all, so
    sizes compare), reporting progress every few pictures. Raises `RenderSetupError` where no
    offscreen OpenGL backend works."""
    urls = []
    for i, image in enumerate(design_stills(mjcfs, WIDTH, HEIGHT)):
        urls.append(data_url(_png(image), "image/png"))
        if (i + 1) % 10 == 0 or i + 1 == len(mjcfs):
            progress(f"pictures: {i + 1}/{len(mjcfs)} designs rendered")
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
        except RenderSetupError as e:
            data["pictures_note"] = f"No pictures: rendering is unavailable on the machine that built this page ({e})."
            progress(f"pictures: none ({e})")
            return
    for d in data["designs"]:
        d["picture"] = cache.get(d["mjcf"]) if d["pictured"] else None
