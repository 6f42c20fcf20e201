"""Model and training configuration of the learned generators, with named presets.

``ModelConfig.method`` is ``"ddgc"`` (RGB + target mask of the whole scene, plane loss) or
``"multifingan"`` (RGB with everything but the target blanked out, a grasp-type stage, no plane
loss); both train and run through the same code in :mod:`ddgc_model`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace

from ddgc_bench.errors import InputError, unknown_name_error
from ddgc_model.losses import LossWeights

__all__ = ["ModelConfig", "PRESETS", "ddgc_config", "preset_fields", "CHECKPOINT_FORMAT", "CHECKPOINT_VERSION"]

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
        for k in ("hidden", "type_spreads", "betas"):
            if k in d:
                d[k] = tuple(d[k])
        if "type_dofs" in d:
            d["type_dofs"] = tuple(tuple(r) for r in d["type_dofs"])
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in d.items() if k in known})

    def replace(self, **changes) -> ModelConfig:
        return replace(self, **changes)


#: Presets: ``cpu-small`` trains in minutes on two CPU cores: a small ResNet at 128², a
#: generator step on every iteration (the critic is a small MLP, the generator step with its
#: refinement costs 5x more, so the paper's one-in-five would leave a CPU run few generator
#: updates), and the adversarial and orientation terms weighted like the geometric ones (100):
#: at the paper's 1 : 100 the rotations drifted away from the object in 4-minute trainings and
#: the model scored below its own initialisation (see ddgc_model/checkpoints/README.md); and it
#: learns only from grasps that approach within 60° of straight down, the cone its inference
#: seeds come from (trained on every direction for the same 12 minutes it scored below its
#: initialisation on top-10 ε). ``paper`` is the published setup (ResNet-50 at 256², batch 100,
#: Adam 1e-4, 800 epochs at constant lr here where the paper decays over the last 400, critic
#: 5 : generator 1, every good grasp).
PRESETS: dict[str, dict] = {
    "cpu-small": dict(encoder="cpu-small", image_size=128, batch_size=32, lr=5e-4, epochs=400,
                      n_critic=1, weights={"disc": 100.0, "orientation": 100.0},
                      train_cone_deg=60.0),
    "paper": dict(encoder="resnet50", image_size=256, batch_size=100, lr=1e-4, epochs=800,
                  n_critic=5),
}


def preset_fields(preset: str, base: LossWeights | None = None) -> dict:
    """The ``ModelConfig`` fields of ``preset``, its loss-weight changes applied to ``base``."""
    if preset not in PRESETS:
        raise unknown_name_error("preset", preset, PRESETS)
    fields = dict(PRESETS[preset])
    fields["weights"] = replace(base or LossWeights(), **fields.get("weights", {}))
    return fields


def ddgc_config(preset: str = "cpu-small", **overrides) -> ModelConfig:
    """DDGC's configuration for ``preset`` (did-you-mean on unknown names)."""
    cfg = ModelConfig(method="ddgc", preset=preset, **preset_fields(preset))
    try:
        return cfg.replace(**overrides)
    except TypeError as exc:
        raise InputError(f"model options: {exc}") from None
