"""The ``ddgc`` method plug-in: a trained generator behind the ddgc-bench method contract.

Inference (paper's simulation experiments): the image feature of the scene (RGB + target mask)
is computed once; N input rotations are drawn with the approach direction within
``cone_deg`` of the negative table normal (uniform on that cap, uniform roll about it); the
translation seed is the target mesh's centre (mean of its surface samples); the generator gives
pose and spread (a checkpoint with ``yaw_aligned`` sees seeds and centre in the
camera-yaw-aligned frame of :mod:`ddgc_model.frames`, its output is rotated back to the world);
the refinement closes each finger to within ``touch_distance`` of the scene's objects; the harness then autograsps from those flexions, filters and scores like any method.

With ``table_aware`` (the default; issue #16) inference respects the table: the seed cap is
:data:`TABLE_AWARE_CONE_DEG` (chosen by measurement on held-out scenes); a hand whose open pose
reaches under the table top is backed off along its approach (at most ``lift_max``); the
refinement stops fingers at the table too (within 1 mm of it) and clamps to the joint limits; candidates whose open
hand collides with any object or the table, whose closing sweep (``sweep_checks`` flexion steps
from open to the refined value) hits the table or another object, or whose finger the table or
another object stops before the target are rejected before ranking (python-fcl on the link
meshes, as the harness), and ``reject_oversample × N`` candidates are drawn so that N survive
(where fewer do, the least-bad rejected fill up to N). The harness closes the returned grasps
from the open hand (``closing="open"``), so it reproduces the closing itself.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from ddgc_bench.config import Closing
from ddgc_bench.methods.contract import GraspMethod, MethodOutput, SceneInput
from ddgc_model.frames import TABLE_AWARE_CONE_DEG, downward_seeds, to_net, world_T_net
from ddgc_model.refinement import TABLE_CONTACT

__all__ = ["DDGCMethod", "TABLE_AWARE_CONE_DEG", "default_checkpoint", "downward_seeds", "forget_model",
           "load_model"]

_CKPT_DIR = Path(__file__).resolve().parent / "checkpoints"


def default_checkpoint(method: str = "ddgc") -> Path:
    """The small checkpoint shipped with the package for ``method`` (``ddgc`` or
    ``multifingan``): ``ddgc_model/checkpoints/<method>-cpu-small.pt``."""
    return _CKPT_DIR / f"{method}-cpu-small.pt"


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


def forget_model(path: str | os.PathLike) -> None:
    """Drop the cached models of checkpoint ``path`` (every content it had), e.g. after each
    validation of a checkpoint being trained, whose every epoch is a new content."""
    key = str(Path(path).resolve())
    for k in [k for k in _loaded if k[0] == key]:
        del _loaded[k]


@dataclass
class DDGCMethod(GraspMethod):
    """DDGC (generative deep dexterous grasping in clutter) as a method plug-in.

    Options: checkpoint (default: the shipped ``cpu-small`` model); device; cone_deg (seed
    approach cone around −z); touch_distance (refinement, m; default: the checkpoint's);
    untrained: True runs a freshly initialised network of the checkpoint's config (the baseline
    a trained model must beat); oversample: generate ``oversample × N`` candidates and return the
    N with the smallest penalty of the model's own geometric losses (collision with any scene
    object, depth below the table, contact distance, with the training weights), best first;
    1 returns the generator's N as they come. table_aware (default True; module notes): lift,
    table-aware refinement, collision rejection, closing from open, cone :data:`TABLE_AWARE_CONE_DEG`;
    False is the earlier inference (cone from the checkpoint, harness closes from the refined
    flexions). lift_max: longest back-off (m) along the approach of an open hand under the
    table; reject_oversample: candidates drawn per returned grasp for the rejection;
    sweep_checks: flexion steps of the closing sweep tested.
    """

    name: ClassVar[str] = "ddgc"
    train_config: ClassVar[str] = "ddgc_model.config:ddgc_config"
    conformance_options: ClassVar[dict] = {}
    checkpoint: str | None = None
    device: str = "cpu"
    cone_deg: float | None = None
    touch_distance: float | None = None
    untrained: bool = False
    oversample: int = 1
    threads: int | None = None
    table_aware: bool = True
    lift_max: float = 0.05
    reject_oversample: int = 4
    sweep_checks: int = 3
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

    def input_files(self) -> dict[str, str]:
        """``{"checkpoint": path}``: the checkpoint file (given or shipped), sent to workers that
        do not share this machine's disk."""
        return {"checkpoint": str(self.checkpoint or default_checkpoint(self.name))}

    def sample(self, scene: SceneInput, n: int, rng: np.random.Generator) -> MethodOutput:
        from ddgc_model.data import object_samples, scene_image

        if self.threads:
            torch.set_num_threads(int(self.threads))
        model, cfg, refine = self._model()
        aware = bool(self.table_aware)
        n_out = n
        factor = max(1, int(self.oversample))
        if aware:
            factor = max(factor, int(self.reject_oversample))
        n = n * factor  # n: candidates generated
        pts_world, nrm_world = [], []
        for mesh, T in zip(scene.meshes, scene.world_T_object):
            p, q = object_samples(mesh, None, cfg.object_points)
            pts_world.append(p @ np.asarray(T)[:3, :3].T + np.asarray(T)[:3, 3])
            nrm_world.append(q @ np.asarray(T)[:3, :3].T)
        centre = pts_world[scene.target].mean(0)
        cone = self.cone_deg if self.cone_deg is not None else (
            TABLE_AWARE_CONE_DEG if aware else cfg.test_cone_deg)
        R0 = downward_seeds(n, cone, rng)
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)  # noqa: E731
        info: dict = {}
        with torch.no_grad():
            image = scene_image(scene.rgb, scene.masks, scene.target, cfg)[None].to(self.device)
            feat, logits = model.encode(image)
            types = None
            if cfg.n_types:
                p = torch.sigmoid(logits[0]).cpu().numpy().astype(np.float64) + 1e-6
                types_np = rng.choice(len(p), size=n, p=p / p.sum())
                types = torch.as_tensor(types_np, device=self.device)
                info = {"type_probabilities": [round(float(v), 4) for v in p],
                        "type_counts": np.bincount(types_np, minlength=len(p)).tolist()}
            pose, spread = self._generate(model, cfg, feat, R0, centre, scene.world_T_camera, types)
            if not aware:
                all_pts = f32(np.concatenate(pts_world))[None].expand(n, -1, 3)
                dofs, touched = refine(pose, spread, all_pts)
                keep = self._select(cfg, pose, dofs, pts_world, nrm_world, scene, n_out) \
                    if n > n_out else torch.arange(n)
            else:
                spread = spread.clamp(refine.posed.dof_lower[0], refine.posed.dof_upper[0])
                pose, lifted = self._lift(pose, spread, scene.table_height)
                dofs, touched, blocked = self._refine_aware(refine, pose, spread, pts_world, scene)
                order = self._select(cfg, pose, dofs, pts_world, nrm_world, scene, n) \
                    if self.oversample > 1 else torch.arange(n)
                keep, n_free = self._reject(pose, dofs, blocked, order, scene, n_out)
                info.update(lifted=float(lifted.float().mean()), candidates=n, returned_free=n_free)
            pose, dofs, touched = pose[keep], dofs[keep], touched[keep]
        out_T = pose.double().cpu().numpy()
        # re-orthonormalise in float64 so the harness's rigidity check holds exactly
        u, _, vt = np.linalg.svd(out_T[:, :3, :3])
        out_T[:, :3, :3] = u @ vt
        out_dofs = dofs.double().cpu().numpy()
        if aware:  # the harness closes from the open hand with the spread; flexions are advice only
            info["refined_flexion_mean"] = float(out_dofs[:, 1:].mean()) if len(out_dofs) else 0.0
            out_dofs[:, 1:] = 0.0
        return MethodOutput(out_T, out_dofs, closing=Closing.OPEN if aware else Closing.FROM_DOFS,
                            info={"checkpoint_sha256": self._state["sha"],
                                  "fingers_touched": float(touched.float().mean()), **info})

    def _generate(self, model, cfg, feat: torch.Tensor, R0: np.ndarray, centre: np.ndarray,
                  world_T_camera: np.ndarray, types: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """The generator's grasps in the world: image features ``feat (1, F)``, seeds ``R0 (n, 3,
        3)`` drawn in the network frame, the target centre ``(3,)`` in the world -> world poses
        ``(n, 4, 4)`` and spreads ``(n,)``. The network frame is the checkpoint's
        (:func:`~ddgc_model.frames.world_T_net`: camera-yaw-aligned when ``cfg.yaw_aligned``)."""
        from ddgc_model.geometry import pose_matrix

        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)  # noqa: E731
        W = world_T_net(world_T_camera, cfg.yaw_aligned)
        c_net, _, _ = to_net(np.linalg.inv(W), points=centre)
        n = len(R0)
        R, spread, T = model.generate(feat.expand(n, -1), f32(R0), f32(c_net).expand(n, 3), types)
        return f32(W) @ pose_matrix(R, T), spread

    def _lift(self, pose: torch.Tensor, spread: torch.Tensor, table_height: float,
              margin: float = 2e-3) -> tuple[torch.Tensor, torch.Tensor]:
        """Back each open hand off along its approach until its lowest surface sample is
        ``margin`` above the table top: ``pose (B, 4, 4)``, ``spread (B,)`` -> lifted pose
        ``(B, 4, 4)`` and ``(B,) bool`` which moved. A hand that would need more than
        ``lift_max`` (or whose approach is within ~78° of horizontal) is left where it is; the
        collision rejection removes it."""
        posed = self._state["refine"].posed
        open_dofs = torch.zeros(len(pose), 4, dtype=pose.dtype, device=pose.device)
        open_dofs[:, 0] = spread
        low = posed.points(pose, open_dofs, "surface")[..., 2].amin(1)           # (B,)
        deficit = (table_height + margin - low).clamp_min(0.0)
        a = pose[:, :3, :3] @ posed.approach                                     # (B, 3) world approach
        rise = (-a[:, 2]).clamp_min(0.0)                                         # height gained per m back
        back = deficit / rise.clamp_min(0.2)
        move = (deficit > 0) & (rise >= 0.2) & (back <= self.lift_max)
        out = pose.clone()
        out[:, :3, 3] = pose[:, :3, 3] - torch.where(move, back, torch.zeros_like(back))[:, None] * a
        return out, move

    def _refine_aware(self, refine, pose: torch.Tensor, spread: torch.Tensor, pts_world, scene,
                      contact: float = TABLE_CONTACT) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Table-aware refinement: ``pose (B, 4, 4)``, ``spread (B,)`` -> ``dofs (B, 4)``,
        ``touched (B, 3) bool`` and ``blocked (B,) bool``.

        Each finger closes until it is within ``touch_distance`` of an object or within
        ``contact`` of the table top (the refinement's touch distance would stop the fingertips
        of a hand over a small object short of it), whichever comes first; blocked: some finger
        is stopped by the table or another object before the target (closing from open, the
        harness would end it there, touching them)."""
        f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)  # noqa: E731
        B = len(pose)
        fd = list(refine.posed.sets.finger_dof)
        on_t, hit_t = refine(pose, spread, f32(pts_world[scene.target])[None].expand(B, -1, 3))
        others = [p for k, p in enumerate(pts_world) if k != scene.target]
        obst = f32(np.concatenate(others) if others else np.full((1, 3), 1e3))[None].expand(B, -1, 3)
        on_o, hit_o = refine(pose, spread, obst, scene.table_height - refine.touch_distance + contact)
        inf = torch.full_like(on_t[:, fd], float("inf"))
        stop_t = torch.where(hit_t, on_t[:, fd], inf)
        stop_o = torch.where(hit_o, on_o[:, fd], inf)
        touched = hit_t | hit_o
        dofs = on_t.clone()
        dofs[:, fd] = torch.where(touched, torch.minimum(stop_t, stop_o), torch.zeros_like(stop_t))
        return dofs, touched, (hit_o & (stop_o < stop_t)).any(1)

    def _reject(self, pose: torch.Tensor, dofs: torch.Tensor, blocked: torch.Tensor, order: torch.Tensor,
                scene, n_out: int) -> tuple[torch.Tensor, int]:
        """Indices of ``n_out`` candidates, taken in ``order (B,)``: first those that pass the
        collision tests (module notes), then where too few do, the rejected with the fewest
        failed tests. Returns the indices and how many passed. ``pose (B, 4, 4)``, ``dofs (B, 4)``."""
        from ddgc_bench.metrics.scene import label_collisions, scene_of
        from ddgc_bench.hand.model import dofs_to_joints

        if "collision" not in self._state or self._state["collision"][0] is not scene:
            placed = [(m, np.asarray(T, dtype=np.float64)) for m, T in zip(scene.meshes, scene.world_T_object)]
            self._state["collision"] = (scene, scene_of(placed, scene.table_height))
        cscene = self._state["collision"][1]
        W = pose.double().cpu().numpy()
        u, _, vt = np.linalg.svd(W[:, :3, :3])
        W[:, :3, :3] = u @ vt
        D = dofs.double().cpu().numpy()
        steps = np.linspace(0.0, 1.0, max(1, int(self.sweep_checks)) + 1)        # 0 = open hand
        others = np.arange(len(scene.meshes)) != scene.target
        order_np = order.cpu().numpy()
        bad = blocked.cpu().numpy().astype(int)                                   # (B,) failed tests
        chosen: list[int] = []
        chunk = max(n_out, 8)
        for s in range(0, len(order_np), chunk):
            idx = order_np[s:s + chunk]
            idx = idx[bad[idx] == 0]   # the refinement already rejects these
            if len(idx):
                scaled = D[idx][None].repeat(len(steps), 0)                        # (S, m, 4)
                scaled[:, :, 1:] *= steps[:, None, None]
                joints = dofs_to_joints(scaled.reshape(-1, 4), validate=False)
                flags, table = label_collisions(np.tile(W[idx], (len(steps), 1, 1)), joints, cscene)
                flags, table = flags.reshape(len(steps), len(idx), -1), table.reshape(len(steps), len(idx))
                open_hit = flags[0].any(1) | table[0]                              # incl. the target
                sweep_hit = (flags[1:][..., others].any(-1) | table[1:]).any(0)
                bad[idx] += 2 * open_hit + sweep_hit
                chosen += [int(i) for i in idx if bad[i] == 0][:n_out - len(chosen)]
            if len(chosen) >= n_out:
                break
        n_free = len(chosen)
        if n_free < n_out:
            rest = [int(i) for i in order_np if i not in set(chosen)]
            rest.sort(key=lambda i: bad[i])  # stable: fewest failed tests, then in order
            chosen += rest[:n_out - n_free]
        return torch.as_tensor(chosen, dtype=torch.long, device=pose.device), n_free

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
        objects = {"obj_points": obj_p, "obj_normals": obj_n, "obj_valid": valid}
        if cfg.collision_mode == "sdf":
            objects.update({k: v[None].expand(m, *v.shape) for k, v in self._scene_sdf(cfg, scene).items()})
        pts = posed.all_points(pose, dofs)
        w = cfg.weights
        contact = pts["contact" if cfg.contact_palm else "finger_contact"]
        penalty = (w.collision * L.scene_collision_loss(cfg.collision_mode, pts["surface"], posed.surface_area_mm2,
                                                        objects, True)
                   + w.plane * L.plane_loss(pts["surface"], f32(np.full(m, scene.table_height)), True)
                   + w.contact * L.contact_loss(contact, obj_p[:, scene.target], w.contact_dead_zone, True))
        return torch.argsort(penalty, stable=True)[:n_out]

    def _scene_sdf(self, cfg, scene) -> dict[str, torch.Tensor]:
        """The scene's SDF grids for the ``"sdf"`` collision loss, world frame (one scene's,
        kept while it is being sampled): obj_sdf ``(K, R, R, R)``, obj_sdf_lo / obj_sdf_hi
        ``(K, 3)``, obj_pose ``(K, 4, 4)``."""
        from ddgc_model.data import object_sdf

        if "sdf" not in self._state or self._state["sdf"][0] is not scene:
            grids = [object_sdf(mesh, None, cfg.sdf_resolution) for mesh in scene.meshes]
            f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32, device=self.device)  # noqa: E731
            self._state["sdf"] = (scene, {"obj_sdf": f32(np.stack([g[0] for g in grids])),
                                          "obj_sdf_lo": f32(np.stack([g[1] for g in grids])),
                                          "obj_sdf_hi": f32(np.stack([g[2] for g in grids])),
                                          "obj_pose": f32(np.stack(scene.world_T_object))})
        return self._state["sdf"][1]

    def config_dict(self) -> dict:
        path = self.checkpoint or str(default_checkpoint(self.name))
        return {"checkpoint": str(path), "device": self.device, "cone_deg": self.cone_deg,
                "touch_distance": self.touch_distance, "untrained": self.untrained,
                "oversample": self.oversample, "table_aware": self.table_aware,
                "lift_max": self.lift_max, "reject_oversample": self.reject_oversample,
                "sweep_checks": self.sweep_checks}
