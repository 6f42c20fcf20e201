"""Objects: sources (pybullet_data, the EGAD-style generator, EGAD/KIT/YCB importers), sanitising,
named sets and TOML user sets, and the content-keyed cache of derived data.

Typical use::

    from ddgc_bench.objects import get_object_set
    objects = get_object_set("egad-val")          # 49 records, meshes loaded on demand
    rec = objects[0]
    rec.mesh(), rec.extents, rec.stable_poses(), rec.sdf().query(points), rec.surface_samples(800)
"""

from .importers import ImportProgress, ImportSummary, NothingImportedError, import_objects
from .record import ObjectRecord
from .sanitize import load_and_sanitize, load_mesh_file, sanitize_mesh
from .sdf import SdfGrid, compute_sdf_grid
from .sets import ObjectSet, get_object_set, list_sets, load_toml_set
from .sources import HOUSEHOLD, household_record, library_records, random_urdf_record, record_for_id

__all__ = [
    "HOUSEHOLD", "ImportProgress", "ImportSummary", "NothingImportedError", "ObjectRecord",
    "ObjectSet", "SdfGrid", "compute_sdf_grid", "get_object_set", "household_record",
    "import_objects", "library_records", "list_sets",
    "load_and_sanitize", "load_mesh_file", "load_toml_set", "random_urdf_record", "record_for_id",
    "sanitize_mesh",
]
