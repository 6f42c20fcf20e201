"""A torch ``Dataset`` over the HDF5 shards made by ``ddgc-bench gen``: one item per (scene,
target object with good grasps); each read draws one of that target's good grasps.

"Good" = the dataset's success label (collision-free in the scene) and force closure (ε > 0);
targets without such grasps fall back to collision-free ones, targets with neither are skipped.
Items are built once at construction (images resized, object samples posed), so an epoch reads
no files. The grasp drawn for item i in epoch e comes from ``SeedSequence((seed, e, i))``: the
same seed gives the same batches whatever the loader does.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch

from ddgc_bench.errors import DataError
from ddgc_model.config import ModelConfig

log = logging.getLogger(__name__)

__all__ = ["SceneGraspDataset", "scene_image", "object_samples", "object_sdf", "pad_sdf", "GRASP_TYPE_TOLERANCE"]

GRASP_TYPE_TOLERANCE = 1e-3  # rad: sampled spreads closer than this are one grasp type
FAR = 1.0e3                  # m: padding for absent objects' samples (never near the hand)


def scene_image(rgb: np.ndarray, masks: np.ndarray, target: int, cfg: ModelConfig) -> torch.Tensor:
    """The network input of one target ``(C, S, S) float32`` from ``rgb (H, W, 3) uint8`` and
    ``masks (H, W)``: DDGC: normalised RGB + the target mask; Multi-FinGAN: normalised RGB with
    every non-target pixel white."""
    from ddgc_model.encoder import image_tensor

    mask = np.asarray(masks) == target
    rgb = np.asarray(rgb)
    if cfg.image_mode == "target-rgb":
        rgb = np.where(mask[..., None], rgb, np.uint8(255))
        return image_tensor(rgb[None], None, cfg.image_size)[0]
    return image_tensor(rgb[None], mask[None], cfg.image_size)[0]


def object_samples(mesh, content_key: str | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` surface samples ``(n, 3)`` and outward normals ``(n, 3)`` of ``mesh``, object frame
    (content-keyed cache)."""
    from ddgc_bench.objects.cache import surface_samples

    return surface_samples(mesh, n, seed=0, content_key=content_key)


def object_sdf(mesh, content_key: str | None, resolution: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The signed-distance grid of ``mesh`` for the ``"sdf"`` collision loss, object frame:
    node values ``(R, R, R) float32`` (axes x, y, z, metres, negative inside; exact distances,
    sign by ray parity: :func:`~ddgc_bench.geometry.sdf.compute_sdf_grid`, content-keyed disk
    cache), the first and last node ``(3,) float64``. The grid spans the mesh bounds padded by
    15 % of the largest extent (at least 5 mm); outside it the loss sees no penetration."""
    from ddgc_bench.objects.cache import sdf_grid

    g = sdf_grid(mesh, resolution=int(resolution), content_key=content_key)
    lo, hi = g.bounds
    return np.asarray(g.values, dtype=np.float32), lo, hi


def pad_sdf(resolution: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A grid for an absent (padding) object: all outside ``(R, R, R)``, box ``[-1, 1]³``."""
    return np.ones((resolution,) * 3, dtype=np.float32), -np.ones(3), np.ones(3)


@dataclass
class _Item:
    scene: int
    target: int
    image: torch.Tensor
    centre: np.ndarray          # (3,)
    R: np.ndarray               # (G, 3, 3)
    T: np.ndarray               # (G, 3)
    spread: np.ndarray          # (G,)
    gtype: np.ndarray           # (G,) int
    type_hot: np.ndarray        # (n_types,)
    obj_points: np.ndarray      # (K, P, 3)
    obj_normals: np.ndarray     # (K, P, 3)
    n_objects: int              # rows of obj_points that are real objects (the rest is padding)
    table_height: float
    sdf_index: np.ndarray | None = None  # (K,) rows of the dataset's sdf bank (collision_mode "sdf")
    obj_pose: np.ndarray | None = None   # (K, 4, 4) objects in the network frame


def _grasp_types(spreads: np.ndarray) -> np.ndarray:
    """Distinct sampled spreads (sorted), merging values within the tolerance."""
    out: list[float] = []
    for s in np.sort(spreads):
        if not out or s - out[-1] > GRASP_TYPE_TOLERANCE:
            out.append(float(s))
    return np.asarray(out)


class SceneGraspDataset(torch.utils.data.Dataset):
    """Training items of a dataset folder for model config ``cfg``.

    ``ds[i]`` -> dict of tensors: image ``(C, S, S)``, centre ``(3,)``, R ``(3, 3)``, spread
    ``()``, T ``(3,)`` (the drawn real grasp), gtype ``()`` long, type_hot
    ``(n_types,)``, obj_points / obj_normals ``(K_max, P, 3)``, obj_valid ``(K_max,)`` bool,
    target ``()`` long, table_height ``()``; with ``cfg.collision_mode == "sdf"`` also obj_sdf
    ``(K_max, R, R, R)``, obj_sdf_lo / obj_sdf_hi ``(K_max, 3)`` (:func:`object_sdf`, object
    frame) and obj_pose ``(K_max, 4, 4)`` (each object in the network frame; padding objects
    get :func:`pad_sdf` far away). Poses, centres and object samples are in the
    network frame (:func:`~ddgc_model.frames.world_T_net`: the world, or with
    ``cfg.yaw_aligned`` the camera-yaw-aligned frame); only scenes of ``cfg.train_levels`` (all
    when empty) are read. After construction ``type_spreads`` and
    ``type_dofs`` hold the grasp types found (see :class:`~ddgc_model.config.ModelConfig`).

    labels: ``{(scene, target): GraspLabels}`` from :func:`~ddgc_model.run_labels.run_labels`
    (a run's best-scored grasps, every one usable) in place of the dataset's own grasp labels;
    only the labelled scenes are read, and each labelled object must be the dataset's
    (``labels_run`` names the run in that error). The dataset then needs no grasps.
    """

    def __init__(self, path, cfg: ModelConfig, seed: int = 0, scenes: list[int] | None = None,
                 progress=None, labels: dict | None = None, labels_run: str | None = None) -> None:
        from ddgc_bench.data.manifest import check_grasp_labels, scene_level
        from ddgc_bench.data.reader import open_dataset
        from ddgc_model.frames import world_T_net

        self.cfg, self.seed, self.epoch = cfg, int(seed), 0
        self.items: list[_Item] = []
        with open_dataset(path) as ds:
            if labels is not None:  # labels from a run (ddgc_model.run_labels) replace the dataset's
                from ddgc_model.run_labels import check_labels

                labelled = sorted({s for s, _ in labels})
                check_labels(labels, {i: list(ds.scene(i).object_ids) for i in labelled if i in ds.indices},
                             labels_run or "labels", path)
                scenes = labelled if scenes is None else sorted(set(scenes) & set(labelled))
            elif not ds.config.grasps:
                raise DataError(f"{path}: the dataset has no grasps; make one with `ddgc-bench gen` "
                                "(grasps are on by default, do not pass --no-grasps)")
            else:
                check_grasp_labels(ds.config, path)
            if len(ds) == 0:
                raise DataError(f"{path}: the dataset holds no finished scenes; run `ddgc-bench gen` first")
            objset = ds.objects()  # the dataset's stored meshes
            self.k_max = max(ds.config.levels)
            samples: dict[str, tuple[np.ndarray, np.ndarray]] = {}
            use_sdf = cfg.collision_mode == "sdf"
            sdf_rows: dict[str, int] = {}
            bank = [pad_sdf(cfg.sdf_resolution)]  # row 0: padding
            all_spread, all_dofs = [], []
            wanted = None if scenes is None else set(scenes)
            indices = [i for i in ds.indices if (wanted is None or i in wanted)
                       and (not cfg.train_levels or scene_level(ds.config, i) in cfg.train_levels)]
            if not indices:
                raise DataError(f"{path}: no scene of clutter level {list(cfg.train_levels)} to learn "
                                "from; generate them with `ddgc-bench gen --levels ...`")
            for n, i in enumerate(indices):
                sc = ds.scene(i)
                net_T_world = np.linalg.inv(world_T_net(sc.world_T_camera, cfg.yaw_aligned))
                pts = np.full((self.k_max, cfg.object_points, 3), FAR)
                nrm = np.zeros((self.k_max, cfg.object_points, 3))
                nrm[..., 2] = 1.0
                sdf_index = np.zeros(self.k_max, dtype=np.int64)
                obj_pose = np.tile(np.eye(4), (self.k_max, 1, 1))
                obj_pose[:, :3, 3] = FAR
                for k, oid in enumerate(sc.object_ids):
                    if oid not in samples:
                        rec = objset.get(oid)
                        samples[oid] = object_samples(rec.mesh(), rec.content_key, cfg.object_points)
                        if use_sdf:
                            sdf_rows[oid] = len(bank)
                            bank.append(object_sdf(rec.mesh(), rec.content_key, cfg.sdf_resolution))
                    p, q = samples[oid]
                    T = net_T_world @ sc.world_T_object[k]   # object in the network frame
                    pts[k] = p @ T[:3, :3].T + T[:3, 3]
                    nrm[k] = q @ T[:3, :3].T
                    obj_pose[k] = T
                    sdf_index[k] = sdf_rows.get(oid, 0)
                for k in range(sc.level):
                    g = sc.grasps.get(k) if labels is None else labels.get((i, k))
                    if g is None or len(g) == 0:
                        continue
                    good = (g.collision_free if labels is None else np.ones(len(g), bool)) & (g.epsilon > 0)
                    if cfg.train_cone_deg < 180.0:  # the approach axis is the palm's +z
                        good &= -g.poses[:, 2, 2] >= np.cos(np.radians(cfg.train_cone_deg))
                    if good.any() and cfg.good_quantile > 0:
                        good &= g.epsilon >= np.quantile(g.epsilon[good], cfg.good_quantile)
                    if not good.any() and labels is None:
                        good = g.collision_free.copy()
                    if not good.any():
                        continue
                    all_spread.append(g.spread[good] if labels is None else g.dofs[good, 0])
                    all_dofs.append(g.dofs[good])
                    poses = net_T_world[None] @ g.poses[good]
                    self.items.append(_Item(
                        scene=i, target=k, image=scene_image(sc.rgb, sc.masks, k, cfg),
                        centre=pts[k].mean(0), R=poses[:, :3, :3], T=poses[:, :3, 3],
                        spread=g.dofs[good, 0], gtype=np.zeros(int(good.sum()), dtype=np.int64),
                        type_hot=np.zeros(0), obj_points=pts, obj_normals=nrm,  # shared, read-only
                        n_objects=sc.level, table_height=float(sc.table.height),
                        sdf_index=sdf_index if use_sdf else None, obj_pose=obj_pose if use_sdf else None))
                if progress is not None:
                    progress(n + 1, len(indices))
        if not self.items:
            raise DataError(f"{path}: no scene object has a collision-free grasp to learn from; "
                            "generate more scenes with `ddgc-bench gen`")
        #: (G, R, R, R) node values and (G, 3) boxes of the objects' SDF grids (row 0: padding)
        self.sdf_values = torch.as_tensor(np.stack([b[0] for b in bank])) if use_sdf else None
        self.sdf_lo = torch.as_tensor(np.stack([b[1] for b in bank]), dtype=torch.float32) if use_sdf else None
        self.sdf_hi = torch.as_tensor(np.stack([b[2] for b in bank]), dtype=torch.float32) if use_sdf else None
        spreads = np.concatenate(all_spread)
        dofs = np.concatenate(all_dofs)
        self.type_spreads = _grasp_types(spreads)
        types_all = np.abs(spreads[:, None] - self.type_spreads[None]).argmin(1)
        self.type_dofs = np.stack([dofs[types_all == t].mean(0) for t in range(len(self.type_spreads))])
        for it in self.items:
            # the canonical sampling spread of each grasp is the dofs' spread (autograsp keeps it)
            it.gtype = np.abs(it.spread[:, None] - self.type_spreads[None]).argmin(1)
            hot = np.zeros(len(self.type_spreads), dtype=np.float32)
            hot[np.unique(it.gtype)] = 1.0
            it.type_hot = hot
        log.info("%s: %d training targets from %d scenes, %d grasp types", path, len(self.items),
                 len(indices), len(self.type_spreads))

    def set_epoch(self, epoch: int) -> None:
        """Draw a fresh grasp per item in each epoch (deterministically)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        it = self.items[i]
        rng = np.random.default_rng(np.random.SeedSequence((self.seed, self.epoch, int(i))))
        j = int(rng.integers(len(it.R)))
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
        valid = np.zeros(self.k_max, dtype=bool)
        valid[: it.n_objects] = True
        out = {"image": it.image, "centre": f32(it.centre), "R": f32(it.R[j]), "T": f32(it.T[j]),
                "spread": f32(it.spread[j]), "gtype": torch.as_tensor(int(it.gtype[j])),
                "type_hot": f32(it.type_hot), "obj_points": f32(it.obj_points),
                "obj_normals": f32(it.obj_normals), "obj_valid": torch.as_tensor(valid),
                "target": torch.as_tensor(it.target), "table_height": f32(it.table_height)}
        if it.sdf_index is not None:
            rows = torch.as_tensor(it.sdf_index)
            out.update(obj_sdf=self.sdf_values[rows], obj_sdf_lo=self.sdf_lo[rows],
                       obj_sdf_hi=self.sdf_hi[rows], obj_pose=f32(it.obj_pose))
        return out
