"""Model and training configuration of the learned generators, with named presets.

``ModelConfig.method`` is ``"ddgc"`` (RGB + target mask of the whole scene, plane loss) or
``"multifingan"`` (RGB with everything but the target blanked out, a grasp-type stage, no plane
loss; :mod:`ddgc_model.multifingan`); both train and run through the same code in :mod:`ddgc_model`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace

from ddgc_bench.errors import InputError, unknown_name_error
from ddgc_model.frames import TABLE_AWARE_CONE_DEG
from ddgc_model.losses import COLLISION_MODES, LossWeights

__all__ = ["ModelConfig", "PRESETS", "ddgc_config", "preset_fields", "with_overrides", "CHECKPOINT_FORMAT",
           "CHECKPOINT_VERSION"]

CHECKPOINT_FORMAT = "ddgc-bench/grasp-generator-checkpoint"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class ModelConfig:
    """Everything that defines a model and its training (saved in every checkpoint).

    image_mode: ``"rgb+mask"`` (DDGC: 4 channels) or ``"target-rgb"`` (Multi-FinGAN: 3 channels,
    non-target pixels set to white). n_types / type_spreads / type_dofs: Multi-FinGAN's grasp
    types (0 for DDGC): here the types are the sampled spreads of the dataset's canonical grasps
    (0°, 45°, 90° by default) and ``type_dofs`` the mean final DOFs of each type's good grasps,
    filled in from the training data.

    Fields added after the first checkpoints default to the behaviour those were trained with
    (a checkpoint without them loads and runs as before); the presets set the new behaviour:
    seed_mode: training input rotations ``"gt-noise"`` (the drawn real grasp's rotation perturbed
    by ``seed_rotation_std``) or ``"test"`` (drawn as at inference, :func:`~ddgc_model.frames.
    downward_seeds` on a cap of ``train_seed_cone_deg``); yaw_aligned: the network sees the scene
    in the camera-yaw-aligned frame (:mod:`ddgc_model.frames`) instead of the world frame;
    plane_sweep_steps: the plane loss also acts on the open hand and on this many intermediate
    flexions between open and refined (0: on the refined hand only); refine_table: the training
    refinement stops each finger at the table top as inference does; train_levels: learn only
    from scenes of these clutter levels (empty: all); collision_mode: the collision loss
    (:data:`~ddgc_model.losses.COLLISION_MODES`): ``"samples"`` (tangent plane of the nearest of
    ``object_points`` surface samples; blind to a hand point whose nearest sample is on a face it
    is in front of) or ``"sdf"`` (each object's signed-distance grid of ``sdf_resolution``³ exact
    node values, :func:`~ddgc_model.data.object_sdf`).
    """

    method: str = "ddgc"
    preset: str = "cpu-small"
    encoder: str = "cpu-small"
    image_size: int = 128
    image_mode: str = "rgb+mask"
    feature_proj: int = 128
    hidden: tuple[int, ...] = (256, 256, 312, 256)
    init_standoff: float = 0.10       # m: initial palm distance from the centre along -approach
    n_types: int = 0
    type_spreads: tuple[float, ...] = ()
    type_dofs: tuple[tuple[float, ...], ...] = ()
    touch_distance: float = 0.01      # m, refinement (t_d)
    contact_palm: bool = True         # the contact loss pulls the palm's contact points too
    sweep_steps: int = 12            # coarse refinement steps (each followed by 8 fine ones)
    object_points: int = 256          # surface samples per scene object for losses/refinement
    good_quantile: float = 0.0        # learn only from a target's grasps with ε at or above this quantile
    train_cone_deg: float = 180.0     # learn only from grasps approaching within this of -table normal
    seed_rotation_std: float = 0.2    # rad, training input-rotation noise
    test_cone_deg: float = 60.0       # inference seeds: approach within this of -table normal
    seed_mode: str = "gt-noise"       # training input rotations: "gt-noise" | "test"
    train_seed_cone_deg: float = TABLE_AWARE_CONE_DEG  # seed cap of seed_mode "test"
    yaw_aligned: bool = False         # scene in the camera-yaw-aligned frame
    plane_sweep_steps: int = 0        # plane loss on the open hand + this many closing steps
    refine_table: bool = False        # the training refinement stops fingers at the table too
    train_levels: tuple[int, ...] = ()  # learn only from scenes of these clutter levels
    collision_mode: str = "samples"   # collision loss: "samples" | "sdf"
    sdf_resolution: int = 32          # nodes per axis of the objects' SDF grids (collision_mode "sdf")
    weights: LossWeights = field(default_factory=LossWeights)
    lr: float = 5e-4
    betas: tuple[float, float] = (0.5, 0.999)
    batch_size: int = 32
    n_critic: int = 5
    epochs: int = 40

    @property
    def in_channels(self) -> int:
        return 4 if self.image_mode == "rgb+mask" else 3

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ModelConfig:
        d = json.loads(text)
        d["weights"] = LossWeights(**d.get("weights", {}))
        for k in ("hidden", "type_spreads", "betas", "train_levels"):
            if k in d:
                d[k] = tuple(d[k])
        if "type_dofs" in d:
            d["type_dofs"] = tuple(tuple(r) for r in d["type_dofs"])
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})

    def replace(self, **changes) -> ModelConfig:
        return replace(self, **changes)

    def __post_init__(self) -> None:
        if self.seed_mode not in SEED_MODES:
            raise unknown_name_error("seed_mode", self.seed_mode, SEED_MODES)
        if self.collision_mode not in COLLISION_MODES:
            raise unknown_name_error("collision_mode", self.collision_mode, COLLISION_MODES)


#: Presets: ``cpu-small`` trains in minutes on two CPU cores: a small ResNet at 128², batch 32,
#: and the paper's / public code's optimisation (adversarial and orientation weights 1, Adam
#: 1e-4 with betas (0.5, 0.999), five critic steps per generator step; issue #16 measured the
#: earlier 100 / 100 / 5e-4 / 1 : 1 recipe leaving the critic's Wasserstein estimate negative in
#: most epochs), training seeds drawn as at inference (``seed_mode="test"``), the scene in the
#: camera-yaw-aligned frame, the plane loss on the open hand and the closing sweep too, the
#: signed-distance collision loss (the sample-based one let the generator hide the hand inside
#: objects: sdfloss branch, ddgc_model/checkpoints/README.md), and only
#: grasps that approach within 60° of straight down (trained on every direction it scored below
#: its initialisation). ``paper`` is the published setup (ResNet-50 at 256², batch 100, Adam
#: 1e-4, 800 epochs at constant lr here where the paper decays over the last 400, critic
#: 5 : generator 1, every good grasp, world frame, ground truth + noise seeds). The figures
#: behind these choices are in ddgc_model/checkpoints/README.md.
PRESETS: dict[str, dict] = {
    "cpu-small": dict(encoder="cpu-small", image_size=128, batch_size=32, lr=1e-4, epochs=400,
                      n_critic=5, train_cone_deg=60.0, seed_mode="test", yaw_aligned=True,
                      plane_sweep_steps=3, collision_mode="sdf"),
    "paper": dict(encoder="resnet50", image_size=256, batch_size=100, lr=1e-4, epochs=800,
                  n_critic=5),
}

SEED_MODES = ("gt-noise", "test")


def preset_fields(preset: str, base: LossWeights | None = None) -> dict:
    """The ``ModelConfig`` fields of ``preset``, its loss-weight changes applied to ``base``."""
    if preset not in PRESETS:
        raise unknown_name_error("preset", preset, PRESETS)
    fields = dict(PRESETS[preset])
    fields["weights"] = replace(base or LossWeights(), **fields.get("weights", {}))
    return fields


def with_overrides(cfg: ModelConfig, overrides: dict) -> ModelConfig:
    """``cfg`` with the fields in ``overrides`` changed (InputError naming an unknown field)."""
    try:
        return cfg.replace(**overrides)
    except TypeError as exc:
        raise InputError(f"model options: {exc}") from None


def ddgc_config(preset: str = "cpu-small", **overrides) -> ModelConfig:
    """DDGC's configuration for ``preset`` (did-you-mean on unknown names); Multi-FinGAN's is
    :func:`ddgc_model.multifingan.multifingan_config`."""
    return with_overrides(ModelConfig(method="ddgc", preset=preset, **preset_fields(preset)), overrides)
