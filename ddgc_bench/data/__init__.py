"""Datasets of generated scenes: the HDF5 schema, sharded atomic writing with a manifest and
checksums, resumable generation, the stored object meshes and canonical grasps that make a
dataset self-contained, the reader API and verification.

Typical use::

    from ddgc_bench.data import open_dataset
    with open_dataset("datasets/egad-val") as ds:
        print(len(ds), ds.levels())
        for scene in ds.iter_scenes(levels=[2]):
            scene.rgb, scene.masks, scene.world_T_object, scene.grasps
"""

from .build import BuildSummary, generate_dataset
from .manifest import GenConfig, Manifest, load_manifest, scene_seed, shard_ranges
from .reader import Dataset, open_dataset
from .verify import VerifyReport, verify_dataset

__all__ = ["BuildSummary", "Dataset", "GenConfig", "Manifest", "VerifyReport", "generate_dataset",
           "load_manifest", "open_dataset", "scene_seed", "shard_ranges", "verify_dataset"]
