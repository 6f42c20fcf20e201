"""The names and one-line descriptions of the named object sets, and the check of a ``--set``.

Nothing here loads a mesh or imports trimesh, so the CLI can check a set name before it imports
anything heavy; :mod:`.sets` builds the sets under these names.
"""

from __future__ import annotations

from pathlib import Path

from ddgc_bench.errors import unknown_name_error

SET_DESCRIPTIONS = {
    "train": "18 YCB + 120 EGAD training objects (paper's training set)",
    "egad-val": "EGAD evaluation set A0..G6 (49)",
    "kit": "KIT object models (152)",
    "egad-val+kit": "EGAD evaluation set + KIT (201)",
    "ycb-train": "the 18 YCB training objects",
    "egad-train": "the 120 EGAD training objects",
    "household": "pybullet_data household-like meshes at real sizes",
    "random-urdfs": "pybullet_data random_urdfs (procedural)",
}


def is_set_file(name: str) -> bool:
    """Whether ``name`` means a TOML set file rather than a named set."""
    return name.endswith(".toml") or (name not in SET_DESCRIPTIONS and Path(name).is_file())


def check_set_name(name: str) -> None:
    """InputError with a did-you-mean when ``name`` is neither a named set nor a set file."""
    if not is_set_file(name) and name not in SET_DESCRIPTIONS:
        raise unknown_name_error("object set", name, SET_DESCRIPTIONS)
