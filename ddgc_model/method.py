"""The ``ddgc`` method plug-in: a trained generator behind the ddgc-bench method contract.

Inference (paper's simulation experiments): the image feature of the scene (RGB + target mask)
is computed once; N input rotations are drawn with the approach direction within
``cone_deg`` of the negative table normal (uniform on that cap, uniform roll about it); the
translation seed is the target mesh's centre (mean of its surface samples); the generator gives
pose and spread; the refinement closes each finger to within ``touch_distance`` of the scene's
objects; the harness then autograsps from those flexions, filters and scores like any method.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from ddgc_bench.geometry.se3 import approach_frames
from ddgc_bench.methods.contract import GraspMethod, MethodOutput, SceneInput

__all__ = ["DDGCMethod", "default_checkpoint", "downward_seeds", "load_model"]

_CKPT_DIR = Path(__file__).resolve().parent / "checkpoints"


def default_checkpoint(method: str = "ddgc") -> Path:
    """The small checkpoint shipped with the package for ``method``."""
    if method == "ddgc":
        return _CKPT_DIR / "ddgc-cpu-small.pt"
    from baselines.multifingan import default_checkpoint as mf

    return mf()


def downward_seeds(n: int, cone_deg: float, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3, 3)`` rotations whose z axis (the approach) is uniform on the cap of half-angle
    ``cone_deg`` around −z, with a uniform roll about it."""
    cos_max = math.cos(math.radians(cone_deg))
    cz = rng.uniform(cos_max, 1.0, n)
    phi = rng.uniform(0.0, 2 * math.pi, n)
    sz = np.sqrt(1.0 - cz**2)
    z = np.stack([sz * np.cos(phi), sz * np.sin(phi), -cz], axis=1)
    return approach_frames(z, rng.uniform(0.0, 2 * math.pi, n), ref_switch=0.99)


_loaded: dict[tuple, tuple] = {}


def load_model(path: str | os.PathLike, method: str, device: str = "cpu"):
    """``(model, cfg, sha256)`` of checkpoint ``path`` (cached per process)."""
    from ddgc_bench.errors import DataError
    from ddgc_model.checkpoint import load_checkpoint
    from ddgc_model.networks import GraspModel

    path = Path(path)
    # keyed by content, so a file rewritten at the same path is loaded (and checked) afresh
    sha = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""
    key = (str(path.resolve()), sha, method, device)
    if key not in _loaded:
        payload = load_checkpoint(path, method)
        cfg = payload["config"]
        model = GraspModel(cfg)
        missing, unexpected = model.load_state_dict(payload["model"], strict=False)
        if [k for k in missing if not k.startswith("critic.")] or unexpected:
            raise DataError(f"{path}: checkpoint weights do not fit its own config (missing "
                            f"{missing[:3]}, unexpected {unexpected[:3]}); retrain it with "
                            f"`ddgc-bench train --method {method}`")
        model.eval().to(device)
        _loaded[key] = (model, cfg, sha)
    return _loaded[key]


@dataclass
class DDGCMethod(GraspMethod):
    """DDGC (generative deep dexterous grasping in clutter) as a method plug-in.

    Options: checkpoint (default: the shipped ``cpu-small`` model); device; cone_deg (seed
    approach cone around −z); touch_distance (refinement, m; default: the checkpoint's);
    untrained: True runs a freshly initialised network of the checkpoint's config (the baseline
    a trained model must beat); oversample: generate ``oversample × N`` candidates and return the
    N with the smallest penalty of the model's own geometric losses (collision with any scene
    object, depth below the table, contact distance, with the training weights), best first;
    1 returns the generator's N as they come.
    """

    name: ClassVar[str] = "ddgc"
    needs_meshes: ClassVar[bool] = True
    conformance_options: ClassVar[dict] = {}
    checkpoint: str | None = None
    device: str = "cpu"
    cone_deg: float | None = None
    touch_distance: float | None = None
    untrained: bool = False
    oversample: int = 1
    threads: int | None = None
    _state: dict = field(default_factory=dict, repr=False, compare=False)

    def _model(self):
        if "model" not in self._state:
            path = Path(self.checkpoint) if self.checkpoint else default_checkpoint(self.name)
            model, cfg, sha = load_model(path, self.name, self.device)
            self._state["file_sha"] = sha
            if self.untrained:
                from ddgc_model.networks import GraspModel

                torch.manual_seed(0)
                fresh = GraspModel(cfg).eval().to(self.device)
                if cfg.n_types:  # keep the data-derived type table; only the networks are fresh
                    fresh.type_dofs.copy_(model.type_dofs)
                model, sha = fresh, "untrained"
            from ddgc_model.geometry import PosedHand
            from ddgc_model.refinement import FingerRefinement

            posed = PosedHand(device=self.device, dtype=torch.float32)
            td = self.touch_distance if self.touch_distance is not None else cfg.touch_distance
            self._state.update(model=model, cfg=cfg, sha=sha, path=str(path),
                               refine=FingerRefinement(posed, td, cfg.sweep_steps))
        s = self._state
        return s["model"], s["cfg"], s["refine"]

    def validate_inputs(self) -> dict[str, str]:
        """Load and check the checkpoint now (readable plain data, this method's, this format,
        hand and dataset schema, weights that fit its config; a DataError naming the file and
        the command that trains a fitting one otherwise): ``{"checkpoint": sha256 of the file}``
        (also with ``untrained``, whose network takes the file's config)."""
        self._model()
        return {"checkpoint": self._state["file_sha"]}

    def sample(self, scene: SceneInput, n: int, rng: np.random.Generator) -> MethodOutput:
        from ddgc_model.data import object_samples, scene_image
        from ddgc_model.geometry import pose_matrix

        if self.threads:
            torch.set_num_threads(int(self.threads))
        model, cfg, refine = self._model()
        n_out, n = n, n * max(1, int(self.oversample))  # n: candidates generated
        pts_world, nrm_world = [], []
        for mesh, T in zip(scene.meshes, scene.world_T_object):
            p, q = object_samples(mesh, None, cfg.object_points)
            pts_world.append(p @ np.asarray(T)[:3, :3].T + np.asarray(T)[:3, 3])
            nrm_world.append(q @ np.asarray(T)[:3, :3].T)
        centre = pts_world[scene.target].mean(0)
        R0 = downward_seeds(n, self.cone_deg if self.cone_deg is not None else cfg.test_cone_deg, rng)
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)  # noqa: E731
        with torch.no_grad():
            image = scene_image(scene.rgb, scene.masks, scene.target, cfg)[None].to(self.device)
            feat, logits = model.encode(image)
            types = None
            info_types = {}
            if cfg.n_types:
                p = torch.sigmoid(logits[0]).cpu().numpy().astype(np.float64) + 1e-6
                types_np = rng.choice(len(p), size=n, p=p / p.sum())
                types = torch.as_tensor(types_np, device=self.device)
                info_types = {"type_probabilities": [round(float(v), 4) for v in p],
                              "type_counts": np.bincount(types_np, minlength=len(p)).tolist()}
            R, spread, T = model.generate(feat.expand(n, -1), f32(R0), f32(centre).expand(n, 3), types)
            pose = pose_matrix(R, T)
            dofs, touched = refine(pose, spread, f32(np.concatenate(pts_world))[None].expand(n, -1, 3))
            if n > n_out:
                keep = self._select(cfg, pose, dofs, pts_world, nrm_world, scene, n_out)
                pose, dofs, touched = pose[keep], dofs[keep], touched[keep]
        out_T = pose.double().cpu().numpy()
        # re-orthonormalise in float64 so the harness's rigidity check holds exactly
        u, _, vt = np.linalg.svd(out_T[:, :3, :3])
        out_T[:, :3, :3] = u @ vt
        return MethodOutput(out_T, dofs.double().cpu().numpy(), closed=False, close_from_dofs=True,
                            info={"checkpoint_sha256": self._state["sha"],
                                  "fingers_touched": float(touched.float().mean()), **info_types})

    def _select(self, cfg, pose, dofs, pts_world, nrm_world, scene, n_out: int) -> torch.Tensor:
        """Indices of the ``n_out`` candidates with the smallest geometric penalty, best first
        (``pts_world`` / ``nrm_world``: per object the world-frame samples and normals)."""
        from ddgc_model import losses as L

        posed = self._state["refine"].posed
        m = len(pose)
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)  # noqa: E731
        obj_p = f32(np.stack(pts_world))[None].expand(m, -1, -1, -1)
        obj_n = f32(np.stack(nrm_world))[None].expand(m, -1, -1, -1)
        valid = torch.ones(m, len(pts_world), dtype=torch.bool, device=self.device)
        pts = posed.all_points(pose, dofs)
        w = cfg.weights
        contact = pts["contact" if cfg.contact_palm else "finger_contact"]
        penalty = (w.collision * L.collision_loss(pts["surface"], posed.surface_area_mm2, obj_p, obj_n, valid, True)
                   + w.plane * L.plane_loss(pts["surface"], f32(np.full(m, scene.table_height)), True)
                   + w.contact * L.contact_loss(contact, obj_p[:, scene.target], w.contact_dead_zone, True))
        return torch.argsort(penalty, stable=True)[:n_out]

    def config_dict(self) -> dict:
        path = self.checkpoint or str(default_checkpoint(self.name))
        return {"checkpoint": str(path), "device": self.device, "cone_deg": self.cone_deg,
                "touch_distance": self.touch_distance, "untrained": self.untrained,
                "oversample": self.oversample}
