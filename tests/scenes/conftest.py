"""Small object sets for the scene tests (household meshes with quick stable poses)."""

from __future__ import annotations

import pytest

from ddgc_bench.objects import ObjectSet, get_object_set

SMALL = ("cube", "toy_cube", "stone", "toy_prism", "toy_cylinder", "jenga", "domino", "lego",
         "mug", "torus", "duck", "bunny")


@pytest.fixture(scope="session")
def small_set() -> ObjectSet:
    """12 household objects (flat-faced, concave, textured ones), stable poses warmed."""
    full = get_object_set("household")
    recs = tuple(full.get(f"pyb-household:{n}") for n in SMALL)
    for r in recs:
        r.stable_poses()
    return ObjectSet("household-small", recs, "test subset")
