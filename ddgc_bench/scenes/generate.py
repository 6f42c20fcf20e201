"""One cluttered scene from (object set, level, seed, config): place, settle, texture, render.

Determinism: a scene is a pure function of the set's objects (their sanitised meshes and stable
poses), ``level``, ``seed`` and the :class:`SceneConfig`; ``index`` is only recorded. Attempt
``a`` (0 first, then one per redraw) draws from three independent streams,
``SeedSequence(seed, spawn_key=(a, s))`` for s = placement, looks, camera, so e.g. switching
textures off does not move the objects. The PyBullet world is reset before each attempt, its
physics is fixed-step with deterministic pair ordering, and TinyRenderer is software, so the same
inputs give bit-identical arrays in any process and whatever it generated before.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from ddgc_bench.errors import DataError, InputError
from ddgc_bench.objects import ObjectSet
from ddgc_bench.rendering import Camera, image_intrinsics, orbit_camera

from .assets import object_assets
from .config import DEFAULT_SCENE_CONFIG, SceneConfig
from .placement import Placement, place_objects
from .scene import Scene, Table
from .settle import pose_motion, settle
from .textures import N_BANK, N_WOOD, projected_uvs, texture_file
from .world import BulletWorld, Look, get_world

log = logging.getLogger(__name__)

_PLACE, _LOOKS, _CAMERA = 0, 1, 2
#: An object whose lowest hull point ends this far below the table top fell off it.
FELL_BELOW = 0.01
#: Flat colours (textures off), one per object index (cycled).
FLAT_COLOURS = ((0.85, 0.33, 0.1), (0.13, 0.47, 0.71), (0.2, 0.63, 0.17), (0.89, 0.1, 0.11),
                (0.58, 0.4, 0.74), (1.0, 0.5, 0.0), (0.65, 0.34, 0.16), (0.97, 0.51, 0.75))


def stream(seed: int, attempt: int, which: int) -> np.random.Generator:
    """The random stream ``which`` of attempt ``attempt`` of the scene seeded ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(attempt), which)))


def make_table(config: SceneConfig) -> Table:
    """The table of every scene made with ``config`` (top face at z = 0)."""
    return Table(height=0.0, size=tuple(float(x) for x in config.table_size),
                 thickness=float(config.table_thickness))


def _looks(placement: Placement, config: SceneConfig, rng: np.random.Generator
           ) -> tuple[Look, list[Look]]:
    return _looks_of(placement.records, config, rng)


def _looks_of(records: list, config: SceneConfig, rng: np.random.Generator) -> tuple[Look, list[Look]]:
    """The table's and each object's look, drawn from ``rng`` in object order."""
    if not config.textures:
        table = Look(rgba=(0.72, 0.72, 0.72, 1.0), name="flat")
        objs = [Look(rgba=(*FLAT_COLOURS[k % len(FLAT_COLOURS)], 1.0), name=f"flat:{k}")
                for k in range(len(records))]
        return table, objs
    w = int(rng.integers(N_WOOD))
    table = Look(texture=texture_file("wood", w), name=f"wood:{w}")
    objs = []
    for rec in records:
        a = object_assets(rec)
        if a.texture is not None and a.vis_uvs is not None:
            objs.append(Look(texture=a.texture, uvs=a.vis_uvs, name=f"own:{a.texture.name}"))
        elif a.texture is not None:  # an image but no UV map: project it like a random one
            objs.append(Look(texture=a.texture, uvs=projected_uvs(a.vis_vertices, rng),
                             name=f"own-projected:{a.texture.name}"))
        else:
            i = int(rng.integers(N_BANK))
            objs.append(Look(texture=texture_file("bank", i), uvs=projected_uvs(a.vis_vertices, rng),
                             name=f"bank:{i}"))
    return table, objs


def _build(world: BulletWorld, placement: Placement, table: Table, config: SceneConfig,
           looks: tuple[Look, list[Look]]) -> None:
    world.reset(config)
    world.add_table(table, config, looks[0])
    for rec, T, look in zip(placement.records, placement.world_T_object, looks[1]):
        world.add_object(object_assets(rec), T, config, look)


def _lowest_points(placement: Placement, poses: np.ndarray) -> np.ndarray:
    """``(K,)`` lowest z of each object's hull at ``poses (K, 4, 4)``."""
    return np.array([float((object_assets(r).hull_vertices @ T[:3, :3].T)[:, 2].min() + T[2, 3])
                     for r, T in zip(placement.records, poses)])


def generate_scene(object_set: ObjectSet, level: int, seed: int, index: int = 0,
                   config: SceneConfig = DEFAULT_SCENE_CONFIG) -> Scene:
    """Generate one scene with ``level`` objects of ``object_set`` (see the module docstring).

    Placement attempts that cannot fill every slot, and settles in which an object turned more
    than ``config.max_rotation_deg``, slid more than ``config.max_slide`` or fell off, are redrawn
    (at most ``config.max_redraws`` times; then the settled attempt that moved least is kept and
    ``stats["over_tolerance"]`` is 1). Raises :class:`DataError` when no attempt could place all
    objects (e.g. objects too large for ``config.placement_size``).
    """
    if not isinstance(level, (int, np.integer)) or level < 1:
        raise InputError(f"level: expected a positive number of objects, got {level!r}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    if len(object_set) == 0:
        raise InputError(f"object set '{object_set.name}' is empty")
    table = make_table(config)
    world = get_world(config.renderer)
    stats = {"attempts": 0, "placement_failures": 0, "settle_redraws": 0, "position_tries": 0,
             "unplaceable_draws": 0}
    best = None  # (badness, attempt, placement, looks, settled, steps, slide, rot)
    last_built = -1
    for attempt in range(config.max_redraws + 1):
        stats["attempts"] += 1
        placement = place_objects(object_set, int(level), stream(seed, attempt, _PLACE), config,
                                  table.height)
        stats["position_tries"] += placement.position_tries
        stats["unplaceable_draws"] += len(placement.unplaceable_ids)
        if not placement.complete:
            stats["placement_failures"] += 1
            continue
        looks = _looks(placement, config, stream(seed, attempt, _LOOKS))
        _build(world, placement, table, config, looks)
        last_built = attempt
        settled, steps = settle(world.cid, world.bodies, config)
        slide, rot = pose_motion(placement.world_T_object, settled)
        fell = bool((_lowest_points(placement, settled) < table.height - FELL_BELOW).any())
        badness = max(float(slide.max()) / config.max_slide if config.max_slide > 0 else np.inf,
                      float(rot.max()) / config.max_rotation_deg if config.max_rotation_deg > 0
                      else np.inf)
        badness = np.inf if fell else badness
        ok = not fell and slide.max() <= config.max_slide and rot.max() <= config.max_rotation_deg
        candidate = (badness, attempt, placement, looks, settled, steps, slide, rot)
        if ok:
            best = candidate
            break
        stats["settle_redraws"] += 1
        log.debug("scene seed %d attempt %d: settle moved objects (slide %.4f m, rotation %.2f°%s); "
                  "redrawing", seed, attempt, slide.max(), rot.max(), ", fell" if fell else "")
        if best is None or badness < best[0]:
            best = candidate
    if best is None:
        raise DataError(
            f"object set '{object_set.name}': could not place {level} objects in "
            f"{config.max_redraws + 1} attempts (placement region {config.placement_size} m, "
            f"{stats['unplaceable_draws']} objects found unplaceable); use a larger "
            "placement_size or fewer objects")
    badness, attempt, placement, looks, settled, steps, slide, rot = best
    over = not (badness <= 1.0)
    if attempt != last_built:
        # the kept attempt is not the one in the world now: rebuild it (deterministic re-run)
        _build(world, placement, table, config, looks)
        settled, steps = settle(world.cid, world.bodies, config)
    if over:
        log.warning("scene seed %d: every attempt moved objects beyond the settle tolerance; "
                    "kept the one that moved least (slide %.4f m, rotation %.2f°)", seed,
                    slide.max(), rot.max())
    cam_rng = stream(seed, attempt, _CAMERA)
    azimuth = (float(config.camera_azimuth_deg) if config.camera_azimuth_deg is not None
               else float(cam_rng.uniform(0.0, 360.0)))
    cam = orbit_camera([0.0, 0.0, table.height + config.camera_target_z], config.camera_distance,
                       config.camera_elevation_deg, azimuth, size=config.image_size,
                       fov_deg=config.camera_fov_deg)
    rgb, depth, masks = world.render(cam, config)
    stats.update({"settle_steps": int(steps), "max_slide": float(slide.max()),
                  "max_rotation_deg": float(rot.max()), "over_tolerance": int(over)})
    info = {"stable_pose_index": [int(i) for i in placement.pose_index],
            "object_textures": [lk.name for lk in looks[1]], "table_texture": looks[0].name,
            "renderer": "egl" if world.hardware else "tiny", "camera_azimuth_deg": azimuth,
            "unplaceable_ids": placement.unplaceable_ids}
    return Scene(index=int(index), seed=int(seed), level=int(level), object_set=object_set.name,
                 object_ids=[r.id for r in placement.records],
                 object_real=np.array([bool(r.real) for r in placement.records]),
                 world_T_object=np.asarray(settled, np.float64), table=table,
                 intrinsics=image_intrinsics(cam, world.hardware), world_T_camera=np.asarray(cam.world_T_camera),
                 rgb=rgb, depth=depth, masks=masks, stats=stats, info=info)


# --------------------------------------------------------------------------- rendering again

@dataclass(frozen=True)
class SceneView:
    """What it takes to render a generated scene again, with some of its objects only (the
    clearance protocol's observation after each removal): the objects' records, the table, the
    looks generation drew (table, per object), the camera and the settings.

    ``looks_recovered``: the looks are the ones generation drew (recovered from the scene's seed
    and checked against its recorded texture names); False: they could not be, and each object
    is drawn in the flat colour of its index instead (:func:`scene_view` logs why).
    """

    records: tuple
    table: Table
    table_look: Look
    object_looks: tuple
    camera: Camera
    config: SceneConfig
    renderer: str
    looks_recovered: bool


def _kept_attempt_candidates(scene: Scene, config: SceneConfig) -> list[int]:
    """The generation attempts that may have made ``scene``: the last one when it was within
    tolerance (generation stops at the first such attempt), else any."""
    stats = scene.stats or {}
    attempts = int(stats.get("attempts", 0) or 0)
    if attempts >= 1 and not int(stats.get("over_tolerance", 0) or 0):
        return [attempts - 1]
    return list(range(config.max_redraws + 1))


def scene_view(object_set: ObjectSet, scene: Scene, config: SceneConfig = DEFAULT_SCENE_CONFIG) -> SceneView:
    """The :class:`SceneView` of ``scene``, generated from ``object_set`` with ``config``.

    The looks are a pure function of the scene's seed, its kept generation attempt and its
    objects (module notes), so they are drawn again and accepted when their names equal the
    recorded ``info["object_textures"]`` and ``info["table_texture"]``; the camera is the
    scene's orbit camera at its recorded azimuth (else its stored pose and intrinsics).
    """
    records = tuple(object_set.get(oid) for oid in scene.object_ids)
    info = scene.info or {}
    want_objs = list(info.get("object_textures") or [])
    want_table = info.get("table_texture")
    looks = None
    for attempt in _kept_attempt_candidates(scene, config):
        table_look, objs = _looks_of(list(records), config, stream(scene.seed, attempt, _LOOKS))
        if [lk.name for lk in objs] == want_objs and table_look.name == want_table:
            looks = (table_look, objs)
            break
    recovered = looks is not None
    if not recovered:
        log.warning("scene %d: the looks generation drew could not be recovered (recorded %s, "
                    "table %s); re-rendered in flat colours", scene.index, want_objs, want_table)
        flat = dataclasses.replace(config, textures=False)
        looks = _looks_of(list(records), flat, np.random.default_rng(0))
    azimuth = info.get("camera_azimuth_deg")
    h = int(np.asarray(scene.rgb).shape[0]) if np.asarray(scene.rgb).ndim == 3 else config.image_size
    if azimuth is not None:
        cam = orbit_camera([0.0, 0.0, scene.table.height + config.camera_target_z], config.camera_distance,
                           config.camera_elevation_deg, float(azimuth), size=h,
                           fov_deg=config.camera_fov_deg)
    else:  # a scene recorded without its azimuth: its stored camera pose
        fy = float(np.asarray(scene.intrinsics)[1, 1])
        cam = Camera(h, h, float(np.degrees(2.0 * np.arctan(0.5 * h / fy))),
                     np.asarray(scene.world_T_camera, np.float64), near=0.01,
                     far=max(5.0, 4 * config.camera_distance))
    renderer = "tiny" if info.get("renderer", "tiny") == "tiny" else config.renderer
    return SceneView(records, scene.table, looks[0], tuple(looks[1]), cam, config, renderer, recovered)


def render_view(view: SceneView, keep, world_T_object: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render the table and the objects ``keep`` (indices into the scene's objects, in the order
    given) at ``world_T_object (len(keep), 4, 4)`` with their looks and the scene's camera:
    ``rgb (H, W, 3) uint8``, ``depth (H, W) float32``, ``masks (H, W) int16`` (k for the k-th
    kept object, -2 table, -1 background), as :meth:`BulletWorld.render`. Nothing is simulated:
    the objects are drawn where they are given."""
    world = get_world(view.renderer)
    world.reset(view.config)
    world.add_table(view.table, view.config, view.table_look)
    poses = np.asarray(world_T_object, np.float64).reshape(-1, 4, 4)
    for k, T in zip(keep, poses):
        world.add_object(object_assets(view.records[int(k)]), T, view.config, view.object_looks[int(k)])
    return world.render(view.camera, view.config)
