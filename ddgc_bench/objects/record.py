"""One object: a stable id, where it came from, and lazy access to its mesh and derived data."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from ddgc_bench.geometry.sdf import DEFAULT_RESOLUTION, SdfGrid

from . import cache


@dataclass(frozen=True)
class ObjectRecord:
    """An object of a set.

    id: stable id, ``<source>:<name>``, e.g. ``pyb-random:042``, ``pyb-household:duck``,
        ``egad-gen:val:A0``, ``egad-gen:train:0007``, ``egad:val:A0``, ``kit:Amicelli``,
        ``ycb:025_mug``.
    source: ``pyb-random``, ``pyb-household``, ``egad-gen``, ``egad``, ``kit``, ``ycb``, ``file``.
    real: True for a mesh imported from a real data set, False for an embedded/generated stand-in.
    provenance: JSON-able description: original file, scale applied, units, what sanitising did.
    loader: builds the sanitised mesh (metres, centre of mass at the origin); called at most once.
    stands_in_for: in a set, the id of the real object this stand-in replaces (e.g. ``ycb:025_mug``).
    texture: a texture image for rendering, when the source has one.
    visual_path: a textured visual mesh in the same frame as :meth:`mesh`, when there is one.
    """

    id: str
    source: str
    real: bool
    provenance: dict[str, Any] = field(compare=False, hash=False)
    loader: Callable[[], trimesh.Trimesh] = field(compare=False, hash=False, repr=False)
    stands_in_for: str | None = None
    texture: Path | None = None
    visual_path: Path | None = None
    _memo: dict = field(init=False, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_memo", {})

    # ------------------------------------------------------------------ mesh
    def _mesh(self) -> trimesh.Trimesh:
        if "mesh" not in self._memo:
            self._memo["mesh"] = self.loader()
        return self._memo["mesh"]

    def mesh(self) -> trimesh.Trimesh:
        """The sanitised mesh (a copy): watertight, metres, centre of mass at the origin."""
        return self._mesh().copy()

    @property
    def content_key(self) -> str:
        """sha256 of the sanitised mesh's vertex/face bytes (the derived-data cache key)."""
        if "key" not in self._memo:
            self._memo["key"] = cache.mesh_content_key(self._mesh())
        return self._memo["key"]

    @property
    def extents(self) -> np.ndarray:
        """``(3,) float64`` axis-aligned bounding-box size in the object frame, metres."""
        return np.asarray(self._mesh().extents, dtype=np.float64)

    @property
    def max_radius(self) -> float:
        """Largest distance from the centre of mass (origin) to a vertex, metres."""
        if "radius" not in self._memo:
            self._memo["radius"] = float(np.linalg.norm(self._mesh().vertices, axis=1).max())
        return self._memo["radius"]

    @property
    def volume(self) -> float:
        """Enclosed volume, m³."""
        return float(self._mesh().volume)

    # ------------------------------------------------------------------ derived (cached)
    def stable_poses(self, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``table_T_object (k, 4, 4) float64`` resting poses and ``probs (k,)`` summing to 1."""
        memo_key = ("poses", seed)
        if memo_key not in self._memo:
            self._memo[memo_key] = cache.stable_poses(self._mesh(), seed=seed,
                                                      content_key=self.content_key)
        return self._memo[memo_key]

    def sdf(self, resolution: int = DEFAULT_RESOLUTION) -> SdfGrid:
        """Signed-distance grid (negative inside) with a vectorised ``query(points (n, 3))``."""
        memo_key = ("sdf", resolution)
        if memo_key not in self._memo:
            self._memo[memo_key] = cache.sdf_grid(self._mesh(), resolution=resolution,
                                                  content_key=self.content_key)
        return self._memo[memo_key]

    def surface_samples(self, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``points (n, 3)`` area-uniform on the surface and outward ``normals (n, 3)``."""
        return cache.surface_samples(self._mesh(), n, seed=seed, content_key=self.content_key)

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict[str, Any]:
        """JSON-able record of which object this is (for outputs that must say what they used)."""
        return {"id": self.id, "source": self.source, "real": self.real,
                "stands_in_for": self.stands_in_for, "content_key": self.content_key,
                "provenance": self.provenance}
