"""Example grasp renders per method (the paper's Fig. 5): the best-ranked grasp of a few targets,
the hand drawn with the scene's objects and table, beside the RGB image the method was given.

Run records hold no grasp poses unless the runner stores ``record["top_grasps"]``: a list, best
first, of ``{"world_T_hand": (4, 4) list, "dofs": (4,) list}`` (final, closed DOFs; optionally
``"epsilon"`` / ``"score"``). Without it, or without the dataset the run read, a method's renders
are skipped and the reason is returned.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from ddgc_bench.report.tables import RunResult, columns

log = logging.getLogger(__name__)

RENDER_DIR = "renders"
HAND_COLOUR = (0.92, 0.92, 0.95, 1.0)
TABLE_COLOUR = (0.12, 0.12, 0.12, 1.0)
NO_POSES = ("its results hold no grasp poses (they were made by an older ddgc-bench); run the "
            "same `ddgc-bench run` command into a new --out to get them")
ALL_FAILED = ("none of its {n} targets was scored (every one failed, e.g. scene {scene} target "
              "{target}: {failure}); fix that, rerun `ddgc-bench run` and then the report")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-")


def pick_targets(keys: list[tuple], n: int) -> list[tuple]:
    """Up to ``n`` of ``keys`` = ``(dataset, level, scene, target)``, spread over the levels:
    the first target of each level from the most cluttered down, then the second, ..."""
    by_level: dict[int, list[tuple]] = {}
    for k in sorted(keys, key=lambda k: (-k[1], k[2], k[3])):
        by_level.setdefault(k[1], []).append(k)
    out: list[tuple] = []
    depth = 0
    while len(out) < n and any(len(v) > depth for v in by_level.values()):
        out.extend(v[depth] for _, v in sorted(by_level.items(), reverse=True) if len(v) > depth)
        depth += 1
    return out[:n]


class _Scenes:
    """Datasets and their objects' meshes opened once per report."""

    def __init__(self) -> None:
        self.datasets: dict[str, object] = {}
        self.meshes: dict[tuple[str, str], object] = {}

    def dataset(self, path: str):
        from ddgc_bench.data.reader import open_dataset

        if path not in self.datasets:
            self.datasets[path] = open_dataset(path)
        return self.datasets[path]

    def mesh(self, path: str, object_id: str):
        """The mesh of ``object_id`` in the dataset at ``path`` (its stored mesh)."""
        key = (path, object_id)
        if key not in self.meshes:
            self.meshes[key] = self.dataset(path).objects().get(object_id).mesh()
        return self.meshes[key]

    def close(self) -> None:
        for ds in self.datasets.values():
            ds.close()


def _camera(scene, grasp_T: np.ndarray, target: int, size: int):
    """A 45° camera on the target, from the side of the hand turned by 60° so the fingers show."""
    from ddgc_bench.rendering import orbit_camera

    centre = np.asarray(scene.world_T_object[target][:3, 3], float)
    palm = grasp_T[:3, 3]
    d = palm - centre
    az = np.degrees(np.arctan2(d[1], d[0])) + 60.0 if np.linalg.norm(d[:2]) > 1e-3 else 30.0
    look = 0.7 * centre + 0.3 * palm
    dist = 0.55 + 2.0 * float(np.linalg.norm(palm - look))  # the open hand spans ~0.3 m
    return orbit_camera(look, dist, elevation_deg=45.0, azimuth_deg=az, size=size)


def render_grasp(scene, meshes: list, world_T_hand: np.ndarray, dofs: np.ndarray, target: int,
                 size: int = 320) -> np.ndarray:
    """The hand at ``world_T_hand (4, 4)`` with ``dofs (4,)`` among the scene's ``meshes``
    (object frames, posed by ``scene.world_T_object``) on its table, beside the scene's RGB
    scaled to the same height: ``(size, size + w, 3) uint8``."""
    import trimesh
    from PIL import Image

    from ddgc_bench.hand import BARRETT, world_link_poses
    from ddgc_bench.hand.meshgen import load_link_meshes
    from ddgc_bench.rendering import render_meshes
    from ddgc_bench.scenes.preview import MASK_COLOURS

    links = world_link_poses(np.asarray(world_T_hand, float)[None], np.asarray(dofs, float)[None],
                             validate=False)[0]
    hand = load_link_meshes()
    verts, faces, poses, colours = [], [], [], []
    for i, link in enumerate(BARRETT.links):
        verts.append(np.asarray(hand[link.mesh].vertices))
        faces.append(np.asarray(hand[link.mesh].faces))
        poses.append(links[i])
        colours.append(HAND_COLOUR)
    for k, m in enumerate(meshes):
        rgb = MASK_COLOURS[k % len(MASK_COLOURS)] / 255.0
        verts.append(np.asarray(m.vertices))
        faces.append(np.asarray(m.faces))
        poses.append(np.asarray(scene.world_T_object[k], float))
        colours.append((*rgb, 1.0) if k == target else (*(0.55 * rgb + 0.25), 1.0))
    t = scene.table
    box = trimesh.creation.box(extents=(t.size[0], t.size[1], t.thickness))
    table_T = np.eye(4)
    table_T[2, 3] = t.height - t.thickness / 2.0
    verts.append(np.asarray(box.vertices))
    faces.append(np.asarray(box.faces))
    poses.append(table_T)
    colours.append(TABLE_COLOUR)
    image, _, _ = render_meshes(verts, faces, poses, colours, _camera(scene, np.asarray(world_T_hand, float),
                                                                      target, size))
    h, w = scene.rgb.shape[:2]
    rgb = np.asarray(Image.fromarray(scene.rgb).resize((max(1, round(w * size / h)), size), Image.NEAREST))
    sep = np.full((size, 4, 3), 255, np.uint8)
    return np.concatenate([image, sep, rgb], axis=1)


def _why_none(runs: list[RunResult]) -> str:
    """Why no target of ``runs`` can be rendered, in the user's terms."""
    records = [rec for r in runs for rec in r.records]
    if records and not any(rec["ok"] for rec in records):
        first = records[0]
        return ALL_FAILED.format(n=len(records), scene=first["scene"], target=first["target"],
                                 failure=first.get("failure", "unknown"))
    return NO_POSES


def render_examples(results: list[RunResult], out: Path, per_method: int = 3, size: int = 320) -> dict:
    """Write ``out/renders/<method>-s<scene>-t<target>.png`` for up to ``per_method`` targets per
    method; where the methods share a dataset they show the same targets.

    Returns ``{"items": [{"method", "object_set", "scene", "target", "level", "object_id",
    "file" (relative to out), "epsilon", "score"}], "skipped": [{"method", "reason"}]}``.
    """
    from ddgc_bench.rendering import save_png

    methods, _ = columns(results)
    usable: dict[str, dict[tuple, tuple]] = {}
    skipped = []
    for m in methods:
        runs = [r for r in results if r.label == m]
        if not runs:
            continue
        found = {(r.dataset_path, rec["level"], rec["scene"], rec["target"]): (r, rec)
                 for r in runs for rec in r.records if rec["ok"] and rec.get("top_grasps")}
        if not found:
            reason = _why_none(runs)
            log.info("renders of %s skipped: %s", m, reason)
            skipped.append({"method": m, "reason": reason})
        else:
            usable[m] = found
    common = set.intersection(*(set(v) for v in usable.values())) if usable else set()
    scenes = _Scenes()
    items = []
    try:
        for m, found in usable.items():
            pool = common if len(common) >= min(per_method, len(found)) else set(found)
            for key in pick_targets(list(pool), per_method):
                r, rec = found[key]
                try:
                    ds = scenes.dataset(r.dataset_path)
                    scene = ds.scene(rec["scene"], images=True, grasps=False)
                    meshes = [scenes.mesh(r.dataset_path, oid) for oid in scene.object_ids]
                except Exception as exc:  # noqa: BLE001 - a missing dataset skips renders, not the report
                    skipped.append({"method": m, "reason": f"the dataset it ran on, {r.dataset_path}, "
                                    f"cannot be read ({exc}); put it back there to get renders"})
                    break
                best = rec["top_grasps"][0]
                image = render_grasp(scene, meshes, np.asarray(best["world_T_hand"], float),
                                     np.asarray(best["dofs"], float), rec["target"], size)
                rel = f"{RENDER_DIR}/{_slug(m)}-{_slug(r.object_set)}-s{rec['scene']:04d}-t{rec['target']}.png"
                save_png(out / rel, image)
                items.append({"method": m, "object_set": r.object_set, "scene": rec["scene"],
                              "target": rec["target"], "level": rec["level"], "object_id": rec["object_id"],
                              "file": rel, "epsilon": best.get("epsilon"), "score": best.get("score")})
    finally:
        scenes.close()
    return {"items": items, "skipped": skipped}
