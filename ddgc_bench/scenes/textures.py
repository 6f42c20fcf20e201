"""Seeded texture maps for objects without their own texture, and wood for the table.

A texture is a pure function of its kind and index (:data:`TEXTURE_VERSION` bumps when the
generator changes), so a scene only records ``("bank", i)`` and every process renders the same
image. The PNG files live under ``<cache>/scenes/textures/v<version>/`` and are written once,
atomically (PyBullet loads textures from files).

Object textures are mapped by a random oblique planar projection (two random orthogonal
directions in the object frame, a random scale and offset), drawn per object from the scene's
seed; UVs stay inside [0, 1] because TinyRenderer does not wrap.
"""

from __future__ import annotations

import colorsys
import logging
from pathlib import Path

import numpy as np
from scipy import ndimage

from ddgc_bench.io import atomic_path
from ddgc_bench.paths import cache_dir

log = logging.getLogger(__name__)

TEXTURE_VERSION = 1
#: Procedural object textures available (index 0 .. N_BANK - 1).
N_BANK = 256
#: Wood variants for the table.
N_WOOD = 8
BANK_SIZE = 128
WOOD_SIZE = 256
PATTERNS = ("noise", "stripes", "checker", "dots", "marble")


def _palette(rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 3) float64`` RGB colours in [0, 1] with distinct hues."""
    h0 = rng.random()
    out = []
    for k in range(n):
        h = (h0 + k / n + rng.uniform(-0.08, 0.08)) % 1.0
        s = rng.uniform(0.35, 0.95)
        v = rng.uniform(0.35, 1.0)
        out.append(colorsys.hsv_to_rgb(h, s, v))
    return np.asarray(out)


def _smooth_noise(rng: np.random.Generator, size: int, cells: int, octaves: int = 3) -> np.ndarray:
    """``(size, size) float64`` fractal value noise in [0, 1]."""
    acc = np.zeros((size, size))
    amp, total = 1.0, 0.0
    for o in range(octaves):
        g = cells * 2 ** o
        grid = rng.random((g + 1, g + 1))
        acc += amp * ndimage.zoom(grid, size / (g + 1), order=1, mode="nearest")[:size, :size]
        total += amp
        amp *= 0.5
    acc /= total
    return (acc - acc.min()) / max(acc.max() - acc.min(), 1e-12)


def procedural_texture(index: int, size: int = BANK_SIZE) -> np.ndarray:
    """Bank texture ``index``: ``(size, size, 3) uint8``, a pure function of ``index``."""
    rng = np.random.default_rng(np.random.SeedSequence([TEXTURE_VERSION, 7, int(index)]))
    kind = PATTERNS[int(index) % len(PATTERNS)]
    yy, xx = np.mgrid[0:size, 0:size] / size
    if kind == "noise":
        t = _smooth_noise(rng, size, int(rng.integers(2, 6)))
        cols = _palette(rng, 3)
        t3 = np.clip(t * 2.0, 0.0, 2.0)
        lo = np.minimum(t3, 1.0)[..., None]
        hi = np.clip(t3 - 1.0, 0.0, 1.0)[..., None]
        img = cols[0] * (1 - lo) + cols[1] * lo * (1 - hi) + cols[2] * hi
    elif kind == "stripes":
        ang = rng.uniform(0, np.pi)
        freq = rng.uniform(3, 12)
        u = np.cos(ang) * xx + np.sin(ang) * yy
        t = (np.sin(2 * np.pi * freq * u) > rng.uniform(-0.5, 0.5)).astype(float)[..., None]
        cols = _palette(rng, 2)
        img = cols[0] * t + cols[1] * (1 - t)
    elif kind == "checker":
        n = int(rng.integers(3, 10))
        t = ((np.floor(xx * n) + np.floor(yy * n)) % 2)[..., None]
        cols = _palette(rng, 2)
        img = cols[0] * t + cols[1] * (1 - t)
    elif kind == "dots":
        n = int(rng.integers(3, 9))
        r = rng.uniform(0.15, 0.4)
        fx, fy = (xx * n) % 1.0 - 0.5, (yy * n) % 1.0 - 0.5
        t = ((fx ** 2 + fy ** 2) < r ** 2).astype(float)[..., None]
        cols = _palette(rng, 2)
        img = cols[0] * t + cols[1] * (1 - t)
    else:  # marble
        turb = _smooth_noise(rng, size, int(rng.integers(2, 5)), octaves=4)
        freq = rng.uniform(2, 6)
        t = (0.5 + 0.5 * np.sin(2 * np.pi * (freq * xx + 2.5 * turb)))[..., None]
        cols = _palette(rng, 2)
        img = cols[0] * t + cols[1] * (1 - t)
    grain = 0.06 * (rng.random((size, size, 1)) - 0.5)
    return np.clip(255.0 * (img + grain), 0, 255).astype(np.uint8)


def wood_texture(index: int, size: int = WOOD_SIZE) -> np.ndarray:
    """Table wood variant ``index``: ``(size, size, 3) uint8`` (grain along the image x axis)."""
    rng = np.random.default_rng(np.random.SeedSequence([TEXTURE_VERSION, 11, int(index)]))
    yy, xx = np.mgrid[0:size, 0:size] / size
    warp = _smooth_noise(rng, size, 2, octaves=3)
    rings = rng.uniform(25, 45)
    phase = rings * (yy + 0.04 * warp + 0.01 * np.sin(2 * np.pi * rng.uniform(1, 3) * xx))
    t = (0.5 + 0.5 * np.sin(2 * np.pi * phase)) ** rng.uniform(2.0, 4.0)
    fibres = ndimage.zoom(rng.random((size, 8)), (1, size / 8), order=1)[:, :size]
    t = np.clip(0.75 * t + 0.25 * fibres, 0.0, 1.0)
    base_h = rng.uniform(0.06, 0.095)
    light = np.array(colorsys.hsv_to_rgb(base_h, rng.uniform(0.3, 0.5), rng.uniform(0.72, 0.88)))
    dark = np.array(colorsys.hsv_to_rgb(base_h, rng.uniform(0.5, 0.7), rng.uniform(0.45, 0.6)))
    img = light * (1 - t[..., None]) + dark * t[..., None]
    return np.clip(255.0 * img, 0, 255).astype(np.uint8)


def _texture_dir() -> Path:
    return cache_dir() / "scenes" / "textures" / f"v{TEXTURE_VERSION}"


def texture_file(kind: str, index: int) -> Path:
    """PNG path of ``("bank" | "wood", index)``, written (atomically) if missing."""
    from PIL import Image

    if kind == "bank":
        make, n = procedural_texture, N_BANK
    elif kind == "wood":
        make, n = wood_texture, N_WOOD
    else:
        raise ValueError(f"unknown texture kind {kind!r}")
    index = int(index) % n
    path = _texture_dir() / f"{kind}_{index:04d}.png"
    if not path.is_file():
        with atomic_path(path) as tmp:
            Image.fromarray(make(index)).save(tmp, format="PNG")
    return path


def projected_uvs(vertices: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random oblique planar UVs ``(V, 2) float64`` in [0, 1] for ``vertices (V, 3)``."""
    v = np.asarray(vertices, np.float64)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    uv = v @ q[:, :2]
    lo, span = uv.min(0), np.maximum(np.ptp(uv, axis=0), 1e-9)
    scale = rng.uniform(0.5, 1.0)
    offset = rng.uniform(0.0, 1.0 - scale, size=2)
    side = span.max()  # keep the aspect ratio: the same scale on both axes
    return np.clip(offset + scale * (uv - lo) / side, 0.0, 1.0)
