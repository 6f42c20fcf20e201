"""Grasps supplied as a file, for ``ddgc-bench score``: read, check, and write them.

One grasp per row; three containers hold the same columns (README "Scoring your own grasps"):

=================  ====================================  =========================================
column             npz / HDF5 (root datasets)            CSV (header row)
=================  ====================================  =========================================
scene              ``scene`` ``(m,)`` int                ``scene``
target             ``target`` ``(m,)`` int, or           ``target``, or ``object_id``
                   ``object_id`` ``(m,)`` str
world_T_hand       ``world_T_hand`` ``(m, 4, 4)`` or     ``T00`` … ``T33`` (row-major: ``Tij`` is
                   ``(m, 16)`` row-major, metres         row i, column j), metres
DOFs               ``dofs`` ``(m, D)`` rad               one column per DOF: ``spread``, ``f1``,
                                                         ``f2``, ``f3`` (the hand model's names)
score (optional)   ``score`` ``(m,)`` float              ``score``
closing (optional) ``closing``: a 0-d string (npz), a    ``closing``: the same value in every row
                   string attribute or dataset (HDF5)
=================  ====================================  =========================================

``closing`` is one of ``open`` (the default), ``from_dofs``, ``none``, as
:class:`~ddgc_bench.methods.contract.MethodOutput`'s. Anything else in the file is an error naming
it, so a misspelt column is never silently ignored. Reading only checks the file on its own;
:func:`ddgc_bench.runner.offline.plan_scoring` checks it against a dataset.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.errors import InputError

FORMATS = {".npz": "npz", ".h5": "hdf5", ".hdf5": "hdf5", ".csv": "csv"}
#: the CSV pose columns, row-major
POSE_COLUMNS = tuple(f"T{i}{j}" for i in range(4) for j in range(4))
CLOSINGS = ("open", "from_dofs", "none")


def _hand(hand):
    from ddgc_bench.methods.contract import _hand as default_hand

    return default_hand(hand)


@dataclass
class GraspTable:
    """The rows of a grasps file: ``scene (m,) int64``; ``target (m,) int64`` or ``object_id
    (m,) str`` (the other None); ``world_T_hand (m, 4, 4) float64``; ``dofs (m, D) float64``;
    ``score (m,) float64`` or None; ``closing``: the file's closing or None when it gives none."""

    path: Path
    format: str
    scene: np.ndarray
    target: np.ndarray | None
    object_id: np.ndarray | None
    world_T_hand: np.ndarray
    dofs: np.ndarray
    score: np.ndarray | None = None
    closing: str | None = None

    def __len__(self) -> int:
        return len(self.scene)


def grasp_file_format(path: str | os.PathLike) -> str:
    """``"npz"``, ``"hdf5"`` or ``"csv"`` from the file's suffix; InputError otherwise."""
    fmt = FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise InputError(f"{path}: unknown grasps file type {Path(path).suffix or '(no suffix)'!r}; "
                         "give a .npz, .h5/.hdf5 or .csv file")
    return fmt


def _expected(hand) -> str:
    return ("scene, target (or object_id), world_T_hand, dofs, and optionally score, closing "
            f"(CSV: scene, target or object_id, T00..T33, {', '.join(hand.dof_names)}[, score][, closing])")


def read_grasp_file(path: str | os.PathLike, hand=None) -> GraspTable:
    """Read and check a grasps file (see the module notes); InputError, one line naming the
    file and what is wrong (unknown or missing columns, wrong shapes, bad values)."""
    hand = _hand(hand)
    path = Path(path)
    fmt = grasp_file_format(path)
    if not path.is_file():
        raise InputError(f"{path}: no such grasps file")
    reader = {"npz": _read_npz, "hdf5": _read_hdf5, "csv": _read_csv}[fmt]
    try:
        cols, closing = reader(path, hand)
    except InputError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: cannot be read as {fmt} ({type(exc).__name__}: {exc})") from None
    return _table(path, fmt, cols, closing, hand)


def _unknown(path: Path, names, known, hand) -> None:
    extra = sorted(set(names) - set(known))
    if extra:
        raise InputError(f"{path}: unknown column(s) {', '.join(map(repr, extra))}; expected "
                         f"{_expected(hand)}")


_ARRAY_KEYS = ("scene", "target", "object_id", "world_T_hand", "dofs", "score", "closing")


def _read_npz(path: Path, hand) -> tuple[dict, str | None]:
    with np.load(path, allow_pickle=False) as z:
        _unknown(path, z.files, _ARRAY_KEYS, hand)
        cols = {k: z[k] for k in z.files if k != "closing"}
        closing = str(z["closing"][()]) if "closing" in z.files else None
    return cols, closing


def _read_hdf5(path: Path, hand) -> tuple[dict, str | None]:
    import h5py

    with h5py.File(path, "r") as f:
        groups = [k for k in f if not isinstance(f[k], h5py.Dataset)]
        if groups:
            raise InputError(f"{path}: unexpected group(s) {', '.join(map(repr, groups))}; the grasps are "
                             f"datasets at the file's root: {_expected(hand)}")
        _unknown(path, list(f), _ARRAY_KEYS, hand)  # other attributes than closing are left alone
        cols = {k: f[k][()] for k in f if k != "closing"}
        raw = f["closing"][()] if "closing" in f else f.attrs.get("closing")
    closing = None if raw is None else (raw.decode() if isinstance(raw, bytes) else str(raw))
    if "object_id" in cols:
        cols["object_id"] = np.array([s.decode() if isinstance(s, bytes) else str(s)
                                      for s in np.asarray(cols["object_id"]).ravel()])
    return cols, closing


def _read_csv(path: Path, hand) -> tuple[dict, str | None]:
    dof_cols = hand.dof_names
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise InputError(f"{path}: empty CSV file; the first row names the columns: {_expected(hand)}")
    header = [h.strip() for h in rows[0]]
    known = ("scene", "target", "object_id", *POSE_COLUMNS, *dof_cols, "score", "closing")
    _unknown(path, header, known, hand)
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(f"{path}: column(s) {', '.join(map(repr, dup))} appear more than once")
    missing = [c for c in (*POSE_COLUMNS, *dof_cols) if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}; expected {_expected(hand)}")
    body = [r for r in rows[1:] if any(cell.strip() for cell in r)]
    at = {h: i for i, h in enumerate(header)}

    def column(name: str, kind):
        out = []
        for r, row in enumerate(body):
            if len(row) != len(header):
                raise InputError(f"{path} line {r + 2}: {len(row)} values, the header has {len(header)}")
            cell = row[at[name]].strip()
            try:
                out.append(kind(cell))
            except ValueError:
                raise InputError(f"{path} line {r + 2}: column {name} = {cell!r} is not "
                                 f"{'an integer' if kind is int else 'a number'}") from None
        return out

    cols: dict = {}
    for name in ("scene", "target"):
        if name in at:
            cols[name] = np.array(column(name, int), dtype=np.int64)
    if "object_id" in at:
        cols["object_id"] = np.array(column("object_id", str), dtype=object)
    if "score" in at:
        cols["score"] = np.array(column("score", float))
    cols["world_T_hand"] = np.array([column(c, float) for c in POSE_COLUMNS]).T.reshape(-1, 4, 4)
    cols["dofs"] = np.array([column(c, float) for c in dof_cols]).T.reshape(-1, len(dof_cols))
    closing = None
    if "closing" in at:
        values = sorted(set(column("closing", str)))
        if len(values) > 1:
            raise InputError(f"{path}: column closing holds {', '.join(map(repr, values))}; one closing per "
                             "file (write one file per closing mode)")
        closing = values[0] if values else None
    return cols, closing


def _table(path: Path, fmt: str, cols: dict, closing: str | None, hand) -> GraspTable:
    for name in ("scene", "world_T_hand", "dofs"):
        if name not in cols:
            raise InputError(f"{path}: missing column {name!r}; expected {_expected(hand)}")
    if ("target" in cols) == ("object_id" in cols):
        raise InputError(f"{path}: give exactly one of the columns target (the object's index in its scene) "
                         "and object_id")
    scene = np.asarray(cols["scene"])
    if scene.ndim != 1:
        raise InputError(f"{path}: scene has shape {scene.shape}, expected (m,)")
    m = len(scene)
    if m == 0:
        raise InputError(f"{path}: holds no grasps")
    T = np.asarray(cols["world_T_hand"])
    if T.shape == (m, 16):
        T = T.reshape(m, 4, 4)
    if T.shape != (m, 4, 4):
        raise InputError(f"{path}: world_T_hand has shape {T.shape}, expected ({m}, 4, 4) or ({m}, 16) "
                         f"(row-major) for the file's {m} rows")
    d = np.asarray(cols["dofs"])
    if d.shape != (m, hand.n_dofs):
        raise InputError(f"{path}: dofs has shape {d.shape}, expected ({m}, {hand.n_dofs}): "
                         f"{', '.join(hand.dof_names)} of the {hand.display_name} in radians")
    table = GraspTable(path, fmt, _ints(path, "scene", scene), None, None,
                       _floats(path, "world_T_hand", T), _floats(path, "dofs", d))
    if "target" in cols:
        table.target = _ints(path, "target", np.asarray(cols["target"]), m)
    else:
        ids = np.asarray(cols["object_id"])
        if ids.shape != (m,):
            raise InputError(f"{path}: object_id has shape {ids.shape}, expected ({m},)")
        table.object_id = np.array([str(s) for s in ids], dtype=object)
    if "score" in cols:
        score = np.asarray(cols["score"])
        if score.shape != (m,):
            raise InputError(f"{path}: score has shape {score.shape}, expected ({m},)")
        table.score = _floats(path, "score", score)
    if closing is not None and closing not in CLOSINGS:
        raise InputError(f"{path}: closing {closing!r} is not one of {', '.join(CLOSINGS)}")
    table.closing = closing
    return table


def _ints(path: Path, name: str, a: np.ndarray, m: int | None = None) -> np.ndarray:
    if m is not None and a.shape != (m,):
        raise InputError(f"{path}: {name} has shape {a.shape}, expected ({m},)")
    if a.dtype.kind not in "iu" and not (a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a))):
        raise InputError(f"{path}: {name} must hold integers (got dtype {a.dtype})")
    a = a.astype(np.int64)
    if (a < 0).any():
        raise InputError(f"{path}: {name} = {int(a[a < 0][0])} in row {int(np.argmax(a < 0))}; indices are >= 0")
    return a


def _floats(path: Path, name: str, a: np.ndarray) -> np.ndarray:
    if a.dtype.kind not in "iuf":
        raise InputError(f"{path}: {name} must hold numbers (got dtype {a.dtype})")
    return a.astype(np.float64)


def write_grasp_file(path: str | os.PathLike, scene, world_T_hand, dofs, *, target=None, object_id=None,
                     score=None, closing: str | None = None, hand=None) -> Path:
    """Write grasps in the format of ``path``'s suffix (npz, HDF5 or CSV; atomically), the
    layout :func:`read_grasp_file` reads: ``scene (m,)``, ``target (m,)`` or ``object_id (m,)``,
    ``world_T_hand (m, 4, 4)``, ``dofs (m, D)``, optional ``score (m,)`` and ``closing``. CSV
    values are written with ``repr`` so they read back bit for bit."""
    from ddgc_bench.io import atomic_path

    hand = _hand(hand)
    fmt = grasp_file_format(path)
    T = np.asarray(world_T_hand, np.float64).reshape(-1, 4, 4)
    cols = {"scene": np.asarray(scene, np.int64)}
    if target is not None:
        cols["target"] = np.asarray(target, np.int64)
    if object_id is not None:
        cols["object_id"] = np.asarray([str(s) for s in object_id])
    cols.update(world_T_hand=T, dofs=np.asarray(dofs, np.float64))
    if score is not None:
        cols["score"] = np.asarray(score, np.float64)
    with atomic_path(path) as tmp:
        if fmt == "npz":
            extra = {} if closing is None else {"closing": np.array(closing)}
            with open(tmp, "wb") as fh:
                np.savez(fh, **cols, **extra)
        elif fmt == "hdf5":
            import h5py

            with h5py.File(tmp, "w") as f:
                for k, v in cols.items():
                    f.create_dataset(k, data=v.astype("S") if k == "object_id" else v)
                if closing is not None:
                    f.attrs["closing"] = closing
        else:
            _write_csv(tmp, cols, closing, hand)
    return Path(path)


def _write_csv(tmp: Path, cols: dict, closing: str | None, hand) -> None:
    key = "target" if "target" in cols else "object_id"
    header = ["scene", key, *POSE_COLUMNS, *hand.dof_names]
    header += ["score"] if "score" in cols else []
    header += ["closing"] if closing is not None else []
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(cols["scene"])):
            row = [int(cols["scene"][i]), cols[key][i] if key == "object_id" else int(cols[key][i])]
            row += [repr(float(v)) for v in cols["world_T_hand"][i].ravel()]
            row += [repr(float(v)) for v in cols["dofs"][i]]
            row += [repr(float(cols["score"][i]))] if "score" in cols else []
            row += [closing] if closing is not None else []
            w.writerow(row)
