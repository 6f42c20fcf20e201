"""Objects: sources (pybullet_data, the EGAD-style generator, EGAD/KIT/YCB importers), sanitising,
named sets and TOML user sets, and the content-keyed cache of derived data.

Typical use::

    from ddgc_bench.objects import get_object_set
    objects = get_object_set("egad-val")          # 49 records, meshes loaded on demand
    rec = objects[0]
    rec.mesh(), rec.extents, rec.stable_poses(), rec.sdf().query(points), rec.surface_samples(800)
"""

from ddgc_bench.lazy import lazy_getattr

#: the package's API, ``name -> submodule``, imported on first use so that the light parts
#: (e.g. :mod:`.names`, which the CLI checks a --set with) load without trimesh
_API = {
    "HOUSEHOLD": "sources", "ImportProgress": "importers", "ImportSummary": "importers",
    "NothingImportedError": "importers", "ObjectRecord": "record",
    "ObjectSet": "sets", "SdfGrid": "sdf", "compute_sdf_grid": "sdf", "get_object_set": "sets",
    "household_record": "sources", "import_objects": "importers", "library_records": "sources",
    "list_sets": "sets", "load_and_sanitize": "sanitize", "load_mesh_file": "sanitize",
    "load_toml_set": "sets", "random_urdf_record": "sources", "record_for_id": "sources",
    "sanitize_mesh": "sanitize",
}

__all__ = sorted(_API)

__getattr__ = lazy_getattr(__name__, _API)
