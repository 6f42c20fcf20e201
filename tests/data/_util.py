"""Helpers for dataset tests: content digests that ignore timestamps and versions."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import h5py
import numpy as np

#: file attributes that may differ between equal datasets (when and from which checkout)
VOLATILE_ATTRS = {"created", "git_commit", "package_version"}


def dataset_content(path: Path) -> dict[str, str]:
    """``{shard file/object path: sha256 of its array bytes, dtype, shape and attributes}`` over
    every shard of the dataset folder ``path`` (timestamps and versions excluded)."""
    out: dict[str, str] = {}
    for shard in sorted(Path(path).glob("shard-*.h5")):
        with h5py.File(shard, "r") as f:
            attrs = {k: str(v) for k, v in f.attrs.items() if k not in VOLATILE_ATTRS}
            out[f"{shard.name}:/"] = json.dumps(attrs, sort_keys=True)

            def visit(name, obj):
                h = hashlib.sha256()
                h.update(json.dumps({k: str(v) for k, v in obj.attrs.items()},
                                    sort_keys=True).encode())
                if isinstance(obj, h5py.Dataset):
                    data = obj[()]
                    arr = np.asarray(data)
                    h.update(f"{arr.dtype}{arr.shape}".encode())
                    h.update(arr.tobytes() if arr.dtype != object
                             else "\0".join(map(str, arr.ravel())).encode())
                out[f"{shard.name}:{name}"] = h.hexdigest()

            f.visititems(visit)
    return out


def manifest_shards(path: Path) -> list[dict]:
    return json.loads((Path(path) / "manifest.json").read_text())["shards"]


def write_manifest(path: Path, doc: dict) -> None:
    """Write ``doc`` as the manifest of dataset folder ``path`` with a valid digest, as ``gen``
    writes one (tests that simulate states gen leaves behind; a hand edit leaves the old digest)."""
    from ddgc_bench.data.manifest import manifest_digest

    doc = {**doc, "digest": manifest_digest(doc)}
    (Path(path) / "manifest.json").write_text(json.dumps(doc, indent=1))


def household_dataset(path: Path, levels: tuple[int, ...] = (1,), seed: int = 2,
                      image_size: int = 48) -> Path:
    """A tiny dataset at ``path``: one scene per level of household objects, no grasps."""
    from ddgc_bench.data import GenConfig, generate_dataset

    generate_dataset(path, GenConfig(object_set="household", levels=levels, scenes_per_level=1,
                                     seed=seed, image_size=image_size, scenes_per_shard=1,
                                     grasps=False))
    return path
