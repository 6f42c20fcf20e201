"""The deterministic ``.npz`` files of a dataset's artifacts (canonical grasps, object meshes).

A file is a function of its arrays alone: an uncompressed zip (``numpy.load`` reads it) of one
``.npy`` member per field in sorted order, each with the fixed date 1980-01-01 and no time, host
or version in it, so equal arrays give equal bytes on every machine (HDF5 writers leave
uninitialised bytes in their files, and compressors differ between zlib builds). Each file
carries ``__schema__`` and ``__schema_version__`` members naming what it holds.
"""

from __future__ import annotations

import io
import zipfile
from typing import Any

import numpy as np

from ddgc_bench.errors import DataError

_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest a zip member can carry

__all__ = ["npz_bytes", "npz_fields"]


def npz_bytes(schema: str, version: int, fields: dict[str, Any]) -> bytes:
    """The file image of ``fields`` (name -> array-like, no object arrays) stamped with
    ``schema`` and ``version``; deterministic (same arrays, same bytes)."""
    members = {"__schema__": np.array(schema), "__schema_version__": np.array(version), **fields}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as z:
        for name in sorted(members):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(members[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_DATE)
            info.external_attr = 0o644 << 16
            z.writestr(info, member.getvalue())
    return buf.getvalue()


def npz_fields(data: bytes, where: str, schema: str, version: int, what: str,
               remedy: str) -> dict[str, np.ndarray]:
    """The fields of a file image written by :func:`npz_bytes` (the two stamps left out);
    DataError naming ``where`` (a ``what``: "canonical grasp file", ...) and ``remedy`` for a
    foreign, damaged or other-version file."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            fields = {name: z[name] for name in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise DataError(f"{where}: not a readable {what} ({exc}); {remedy}") from None
    if str(fields.pop("__schema__", "")) != schema:
        raise DataError(f"{where}: not a {what}; {remedy}")
    found = fields.pop("__schema_version__", None)
    found = -1 if found is None else int(found)
    if found != version:
        raise DataError(f"{where}: {what} version {found}, this ddgc-bench reads {version}; {remedy}")
    return fields
