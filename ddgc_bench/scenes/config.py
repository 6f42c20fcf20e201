"""The knobs of scene generation, in one frozen dataclass (part of what a scene is a function of)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ddgc_bench.errors import InputError

RENDERERS = ("tiny", "auto", "egl")


@dataclass(frozen=True)
class SceneConfig:
    """Scene generation settings (metres, degrees where the name says so, seconds).

    Table and placement
        table_size: ``(x, y)`` extent of the table top (top face at z = 0, centred at the origin).
        table_thickness: of the table box.
        placement_size: ``(x, y)`` of the centred region the objects' footprints must lie in
            (kept well inside the table and the camera's view).
        clearance: least distance between two placed objects (between their convex hulls,
            which are also what the physics uses).
        max_position_tries: random (yaw, x, y) tries for one drawn object before it is given up
            as unplaceable (counted in ``stats["unplaceable_draws"]``) and another is drawn.
        max_object_draws: objects drawn for one scene at most, placeable or not; past it the
            attempt fails and the scene is redrawn.

    Settle (PyBullet, DIRECT, objects = convex hulls of their meshes, table = static box)
        time_step: fixed physics step (240 Hz, PyBullet's default).
        settle_time: at most this much simulated time; settle_min_time: at least this much.
        rest_linear_velocity / rest_angular_velocity: the settle ends early once every object is
            slower than both (checked every ``rest_check_every`` steps).
        friction: lateral friction of objects and table; density: kg/m³ for the masses.
        max_rotation_deg / max_slide: an attempt whose objects turned (full rotation angle) or
            moved in x-y more than these during the settle, or fell below the table top, is
            redrawn with a derived seed (``stats["settle_redraws"]``).
        max_redraws: redraws at most; when all attempts fail, the attempt with the least motion
            is kept and ``stats["over_tolerance"]`` is 1.

    Camera and rendering
        image_size: square images, pixels.
        camera_elevation_deg: 45° as in DDGC. camera_distance: eye to the table centre.
        camera_fov_deg: vertical field of view. camera_azimuth_deg: fixed azimuth, or None (the
            default) for a uniformly random azimuth per scene, drawn from the scene's seed.
        camera_target_z: height of the look-at point above the table centre.
        shadows: TinyRenderer shadow pass.
        light_direction: towards the light, world frame.
        textures: apply textures (the object's own, else a seeded random one; wood for the
            table); False renders flat per-object colours.
        renderer: ``"tiny"`` (software TinyRenderer, the default: identical images on every
            machine), ``"egl"`` (PyBullet's EGL hardware renderer; an error if unavailable) or
            ``"auto"`` (EGL when a probe in a subprocess succeeds, else tiny).
    """

    table_size: tuple[float, float] = (0.8, 0.8)
    table_thickness: float = 0.05
    placement_size: tuple[float, float] = (0.3, 0.3)
    clearance: float = 0.003
    max_position_tries: int = 40
    max_object_draws: int = 12

    time_step: float = 1.0 / 240.0
    settle_time: float = 0.5
    settle_min_time: float = 0.1
    rest_linear_velocity: float = 2e-3
    rest_angular_velocity: float = 2e-2
    rest_check_every: int = 12
    friction: float = 0.8
    density: float = 500.0
    max_rotation_deg: float = 5.0
    max_slide: float = 0.01
    max_redraws: int = 8

    image_size: int = 256
    camera_elevation_deg: float = 45.0
    camera_distance: float = 0.6
    camera_fov_deg: float = 45.0
    camera_azimuth_deg: float | None = None
    camera_target_z: float = 0.0
    shadows: bool = True
    light_direction: tuple[float, float, float] = (0.4, -0.3, 1.0)
    textures: bool = True
    renderer: str = "tiny"

    def __post_init__(self) -> None:
        for name in ("table_size", "placement_size", "light_direction"):  # JSON gives lists
            try:
                object.__setattr__(self, name, tuple(float(x) for x in getattr(self, name)))
            except (TypeError, ValueError):
                raise InputError(f"SceneConfig.{name}: expected numbers, got "
                                 f"{getattr(self, name)!r}") from None
        pos = {"table_thickness": self.table_thickness, "time_step": self.time_step,
               "settle_time": self.settle_time, "camera_distance": self.camera_distance,
               "density": self.density}
        for name, v in pos.items():
            if not v > 0:
                raise InputError(f"SceneConfig.{name}: must be > 0, got {v}")
        for name in ("table_size", "placement_size"):
            v = getattr(self, name)
            if len(v) != 2 or not all(x > 0 for x in v):
                raise InputError(f"SceneConfig.{name}: expected two positive sizes, got {v}")
        if len(self.light_direction) != 3:
            raise InputError(f"SceneConfig.light_direction: expected 3 numbers, got {self.light_direction}")
        if any(p > t for p, t in zip(self.placement_size, self.table_size)):
            raise InputError(f"SceneConfig.placement_size {self.placement_size} is larger than "
                             f"table_size {self.table_size}; shrink it")
        if not 8 <= self.image_size <= 4096:
            raise InputError(f"SceneConfig.image_size: expected 8..4096 pixels, got {self.image_size}")
        if not 0 < self.camera_fov_deg < 180:
            raise InputError(f"SceneConfig.camera_fov_deg: expected (0, 180), got {self.camera_fov_deg}")
        for name in ("max_position_tries", "max_object_draws", "rest_check_every"):
            if getattr(self, name) < 1:
                raise InputError(f"SceneConfig.{name}: must be >= 1, got {getattr(self, name)}")
        if self.max_redraws < 0:
            raise InputError(f"SceneConfig.max_redraws: must be >= 0, got {self.max_redraws}")
        if self.renderer not in RENDERERS:
            raise InputError(f"SceneConfig.renderer: unknown '{self.renderer}'; choose one of "
                             f"{', '.join(RENDERERS)}")

    def to_dict(self) -> dict:
        """JSON-able dict of every field (for provenance records)."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


DEFAULT_SCENE_CONFIG = SceneConfig()
