"""A set of BH8-280 grasps as a struct of arrays (graspnetAPI / ACRONYM style).

Every per-grasp field is an array whose first axis is the grasp; ``frame`` names the frame of
``poses`` (``"object"``: object_T_hand, ``"world"``: world_T_hand). ``joints`` are the hand's 8 joint
values after the autograsp: with breakaway (a proximal link stopped while its DOF kept closing)
they are **not** the coupling of ``dofs``, so both are stored; when only DOFs are known, joints
are derived from them by the coupling (:func:`ddgc_bench.hand.dofs_to_joints`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any, Sequence

import numpy as np

from ddgc_bench.errors import DataError, InputError
from ddgc_bench.geometry.se3 import check_rigid
from ddgc_bench.hand.model import check_dofs, check_joints, dofs_to_joints

__all__ = ["GraspSet", "FRAMES", "GRASP_SET_SCHEMA"]

FRAMES = ("object", "world")
#: Version of the :meth:`GraspSet.to_dict` layout.
GRASP_SET_SCHEMA = 1

_ARRAYS = ("poses", "dofs", "joints", "epsilon", "volume", "collision_free",
           "approach", "roll", "standoff", "spread")


@dataclass(frozen=True)
class GraspSet:
    """n grasps.

    poses ``(n, 4, 4) float64`` in ``frame``; dofs ``(n, 4)`` (spread, f1, f2, f3) rad;
    joints ``(n, 8)`` rad; epsilon ``(n,)`` (−1: not force closure; NaN: not evaluated, as for
    the in-scene labels of grasps that cannot be collision-free, see
    :func:`~ddgc_bench.grasps.transfer.label_in_scene`); volume ``(n,)`` (GWS hull volume);
    collision_free ``(n,) bool`` (the paper's success label once labelled in a scene; for
    canonical grasps: the hand does not penetrate the object at the start pose);
    sampling parameters: approach ``(n, 3)`` unit approach direction (palm +z) in ``frame``,
    roll ``(n,)`` rad about it, standoff ``(n,)`` m palm-to-surface, spread ``(n,)`` rad;
    extra: further per-grasp arrays (``n_contacts``, ``start_collision``, ...);
    meta: JSON-able description (object id, content key, sampling parameters, versions).
    """

    poses: np.ndarray
    dofs: np.ndarray
    joints: np.ndarray
    epsilon: np.ndarray
    volume: np.ndarray
    collision_free: np.ndarray
    approach: np.ndarray
    roll: np.ndarray
    standoff: np.ndarray
    spread: np.ndarray
    frame: str = "object"
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise InputError(f"frame: must be one of {', '.join(FRAMES)}, got {self.frame!r}")
        n = len(self.poses)
        shapes = {"poses": (n, 4, 4), "dofs": (n, 4), "joints": (n, 8), "epsilon": (n,),
                  "volume": (n,), "collision_free": (n,), "approach": (n, 3), "roll": (n,),
                  "standoff": (n,), "spread": (n,)}
        for name, shape in shapes.items():
            a = getattr(self, name)
            if a.shape != shape:
                raise InputError(f"{name}: expected shape {shape}, got {a.shape}")
        for k, a in self.extra.items():
            if len(a) != n:
                raise InputError(f"extra[{k!r}]: expected {n} entries, got {len(a)}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(cls, poses, dofs, joints=None, epsilon=None, volume=None, collision_free=None,
               approach=None, roll=None, standoff=None, spread=None, frame: str = "object",
               extra: dict | None = None, meta: dict | None = None) -> "GraspSet":
        """Validated construction; missing fields get defaults (joints from the DOF coupling,
        epsilon −1, volume 0, collision_free True, approach = palm +z of the pose, roll and
        standoff NaN, spread = dofs[:, 0]). Raises :class:`InputError` naming the argument for
        NaN or non-rigid poses, out-of-range DOFs/joints, or shape mismatches."""
        P = check_rigid(poses, "poses")
        if P.ndim == 2:
            P = P[None]
        n = len(P)
        D = check_dofs(dofs, "dofs")
        if len(D) != n:
            raise InputError(f"dofs: expected {n} rows to match poses, got {len(D)}")
        J = dofs_to_joints(D, validate=False) if joints is None else check_joints(joints, "joints")

        def vec(x, name, default, dtype=np.float64, width=None):
            if x is None:
                return np.full((n,) if width is None else (n, width), default, dtype=dtype)
            a = np.asarray(x, dtype=dtype)
            want = (n,) if width is None else (n, width)
            if a.shape != want:
                raise InputError(f"{name}: expected shape {want}, got {a.shape}")
            return a

        app = P[:, :3, 2].copy() if approach is None else vec(approach, "approach", 0.0, width=3)
        eps = vec(epsilon, "epsilon", -1.0)
        if np.isnan(eps).any():
            raise InputError("epsilon: contains NaN; use -1 for grasps without force closure")
        return cls(P, D, J, eps, vec(volume, "volume", 0.0),
                   vec(collision_free, "collision_free", True, bool), app,
                   vec(roll, "roll", np.nan), vec(standoff, "standoff", np.nan),
                   D[:, 0].copy() if spread is None else vec(spread, "spread", 0.0),
                   frame, {k: np.asarray(v) for k, v in (extra or {}).items()}, dict(meta or {}))

    def __len__(self) -> int:
        return len(self.poses)

    # ------------------------------------------------------------------ set operations
    def select(self, index) -> "GraspSet":
        """The grasps at ``index`` (bool mask ``(n,)`` or integer indices)."""
        idx = np.asarray(index)
        if idx.dtype == bool and idx.shape != (len(self),):
            raise InputError(f"index: boolean mask must have shape ({len(self)},), got {idx.shape}")
        kw = {k: getattr(self, k)[idx] for k in _ARRAYS}
        return replace(self, **kw, extra={k: v[idx] for k, v in self.extra.items()})

    @staticmethod
    def concat(sets: Sequence["GraspSet"]) -> "GraspSet":
        """Concatenate sets of the same frame; extras kept when every set has them; meta of the
        first set."""
        sets = list(sets)
        if not sets:
            raise InputError("sets: nothing to concatenate")
        frames = {s.frame for s in sets}
        if len(frames) > 1:
            raise InputError(f"sets: cannot concatenate grasps in different frames {sorted(frames)}")
        kw = {k: np.concatenate([getattr(s, k) for s in sets]) for k in _ARRAYS}
        common = set.intersection(*(set(s.extra) for s in sets))
        extra = {k: np.concatenate([s.extra[k] for s in sets]) for k in sorted(common)}
        return GraspSet(**kw, frame=sets[0].frame, extra=extra, meta=dict(sets[0].meta))

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict[str, Any]:
        """Flat dict of arrays (``extra/<name>`` for extras) plus ``frame``, ``meta`` (JSON text)
        and ``schema``; round-trips through :meth:`from_dict` and ``np.savez``."""
        import json

        d: dict[str, Any] = {k: getattr(self, k) for k in _ARRAYS}
        d.update({f"extra/{k}": v for k, v in self.extra.items()})
        d["frame"] = np.array(self.frame)
        d["meta"] = np.array(json.dumps(self.meta, sort_keys=True))
        d["schema"] = np.array(GRASP_SET_SCHEMA)
        return d

    @classmethod
    def from_dict(cls, d) -> "GraspSet":
        """Inverse of :meth:`to_dict` (accepts an ``np.load`` result). Raises :class:`DataError`
        for a missing field or another schema version."""
        import json

        keys = set(d.keys()) if hasattr(d, "keys") else set(d.files)
        missing = [k for k in (*_ARRAYS, "frame", "schema") if k not in keys]
        if missing:
            raise DataError(f"grasp set: missing field(s) {', '.join(missing)}; regenerate the grasps")
        schema = int(np.asarray(d["schema"]))
        if schema != GRASP_SET_SCHEMA:
            raise DataError(f"grasp set: schema {schema} is not the supported {GRASP_SET_SCHEMA}; "
                            "regenerate the grasps")
        meta = json.loads(str(np.asarray(d["meta"]))) if "meta" in keys else {}
        extra = {k[len("extra/"):]: np.asarray(d[k]) for k in sorted(keys) if k.startswith("extra/")}
        kw = {k: np.asarray(d[k]) for k in _ARRAYS}
        kw["collision_free"] = kw["collision_free"].astype(bool)
        return cls(**kw, frame=str(np.asarray(d["frame"])), extra=extra, meta=meta)

    def summary(self) -> dict[str, Any]:
        """Counts: grasps, collision-free, force closure (epsilon > 0), mean epsilon of those."""
        fc = self.epsilon > 0
        return {"n": len(self), "collision_free": int(self.collision_free.sum()),
                "force_closure": int(fc.sum()),
                "mean_epsilon_fc": float(self.epsilon[fc].mean()) if fc.any() else 0.0}


assert {f.name for f in fields(GraspSet)} >= set(_ARRAYS)
