"""Grasp metrics: the one grasp evaluator (evaluator: closing, contacts, quality), epsilon / volume
quality (quality), interpenetration volumes (interpenetration), and the scene scoring geometry the
harness and the dataset's in-scene labels share (scene: target frame, obstacles, collision-free)."""

from ddgc_bench.metrics.evaluator import (
    Closing,
    GraspEvaluation,
    ObjectGeometry,
    evaluate_grasps,
)

from ddgc_bench.metrics.interpenetration import (
    Interpenetration,
    hand_interpenetration,
    intersection_volume,
    volume_below_plane,
)
from ddgc_bench.metrics.quality import (
    BatchQuality,
    QualityResult,
    Reason,
    epsilon_batch,
    epsilon_quality,
    friction_coefficient,
    object_reference,
    primitive_wrenches,
)

from ddgc_bench.metrics.scene import (
    collision_free,
    label_collisions,
    object_field,
    object_geometry,
    scene_of,
    static_collisions,
    static_links,
    target_frame,
)

__all__ = [
    "BatchQuality", "Closing", "GraspEvaluation", "ObjectGeometry", "evaluate_grasps", "Interpenetration", "QualityResult", "Reason", "epsilon_batch",
    "epsilon_quality", "friction_coefficient", "hand_interpenetration", "intersection_volume",
    "object_reference", "primitive_wrenches", "volume_below_plane",
    "collision_free", "label_collisions", "object_field", "object_geometry", "scene_of",
    "static_collisions", "static_links", "target_frame",
]
