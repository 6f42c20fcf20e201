"""The grasp-method contract: what a method is given and what it must return.

A method sees one scene and one target object and returns N candidate grasps. It never scores
them: the harness times the call, closes the fingers where the method leaves clearance
(autograsp), removes grasps that collide with the table or the other objects, and computes every
metric itself.

Conventions: metres and radians; ``world_T_hand`` is the palm frame of the hand (approach
direction = palm +z) in the world; DOFs are the hand's, in its model's order: for the BH8-280
(the default, :data:`~ddgc_bench.hand.model.BARRETT`) ``(spread, f1, f2, f3)``. The output check
reads the DOF count and limits from the hand model it is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ddgc_bench.config import DOF_LIMIT_SLACK, Closing
from ddgc_bench.errors import DdgcBenchError


@dataclass(frozen=True)
class SceneInput:
    """What a method may look at for one target.

    rgb ``(H, W, 3) uint8``; depth ``(H, W) float32`` metres; masks ``(H, W) int16`` (k for object
    k, -1 background, -2 table); intrinsics ``(3, 3)``; world_T_camera ``(4, 4)`` (OpenCV frame).
    object_ids ``(K,)``; world_T_object ``(K, 4, 4)``; meshes: the K object meshes in their own
    frames (``trimesh.Trimesh``), for methods that plan on geometry as the paper's simulation
    experiments do; table_height: the table top is the plane z = table_height; target: index of
    the object to grasp.
    """

    rgb: np.ndarray
    depth: np.ndarray
    masks: np.ndarray
    intrinsics: np.ndarray
    world_T_camera: np.ndarray
    object_ids: tuple[str, ...]
    world_T_object: np.ndarray
    meshes: tuple
    table_height: float
    target: int
    scene_index: int = 0
    object_set: str = ""

    @property
    def target_mask(self) -> np.ndarray:
        """``(H, W) bool`` pixels of the target object."""
        return self.masks == self.target


@dataclass
class MethodOutput:
    """The grasps a method returns for a request of N (at most N).

    world_T_hand ``(m, 4, 4) float64``; dofs ``(m, 4) float64`` (m ≤ N); closing: how the harness
    brings the fingers onto the object (:class:`~ddgc_bench.config.Closing`, or its value as a
    string): ``"open"`` (default: the method leaves clearance, the harness closes from fully open
    with ``dofs``' spread), ``"from_dofs"`` (from ``dofs``' flexions, as GraspIt! auto-grasps from
    the planned posture) or ``"none"`` (the fingers are already closed: the DOFs are final, no
    autograsp); info: anything method-specific (JSON-able), recorded with the results.
    """

    world_T_hand: np.ndarray
    dofs: np.ndarray
    closing: Closing = Closing.OPEN
    info: dict[str, Any] = field(default_factory=dict)


class MethodError(DdgcBenchError):
    """A method failed or returned something malformed for one target (recorded, run goes on)."""


class GraspMethod:
    """Base class of grasp methods (subclassing is optional: the contract is duck-typed).

    A method class has a ``name``, is built from keyword options (``Method(**options)``; every
    option has a default so ``Method()`` works), and implements :meth:`sample`. A trainable
    method also names its model configuration function in ``train_config``.
    """

    name: ClassVar[str] = "base"
    #: a trainable method's model configuration function as a lazy ``"module:function"``:
    #: ``function(preset, **overrides)`` returns the :class:`~ddgc_model.config.ModelConfig`
    #: that ``ddgc-bench train --method NAME`` trains (read through
    #: :func:`ddgc_bench.methods.registry.model_config`); None: the method is not trainable
    train_config: ClassVar[str | None] = None

    def sample(self, scene: SceneInput, n: int, rng: np.random.Generator) -> MethodOutput:
        """Return ``n`` grasps for ``scene.target``; draw all randomness from ``rng``."""
        raise NotImplementedError

    def config_dict(self) -> dict[str, Any]:
        """The method's options, JSON-able, recorded with the results."""
        return {}

    def validate_inputs(self) -> dict[str, str]:
        """Check the configuration before any target runs and name the files the results
        depend on (optional hook; the runner calls it once in its own process, and again where
        each worker builds the method).

        Raise a :class:`~ddgc_bench.errors.DdgcBenchError` (one line naming the file or option
        and what to do) for a configuration that cannot work: a missing, unreadable or foreign
        model file, one of another method or code version. Return ``{role: sha256}`` of each
        input file (e.g. ``{"checkpoint": "9f2c..."}``); it is part of the run's key, so results
        made with another file's content are never mixed with these. Default: nothing to check.
        """
        return {}

    def input_files(self) -> dict[str, str]:
        """The files the method reads, ``{option name: path}`` (optional hook, e.g.
        ``{"checkpoint": "/path/model.pt"}``). A run on workers that do not share this machine's
        disk (a Dask cluster) sends each file's bytes to the workers, which build the method with
        that option pointing at their own copy (checked against :meth:`validate_inputs`' sha256
        there). Default: none (a method that reads a file it does not name here needs that file
        at the same path on every worker)."""
        return {}


def _hand(hand):
    """``hand``, or the BH8-280 (:data:`~ddgc_bench.hand.model.BARRETT`) when None."""
    if hand is not None:
        return hand
    from ddgc_bench.hand.model import BARRETT  # lazy: the CLI's name checks import this package

    return BARRETT


def limit_dofs(dofs: np.ndarray, method: str, slack: float | None = None, hand=None) -> np.ndarray:
    """DOFs ``(m, D)`` (D = the hand's DOFs, 4 for the BH8-280) as float64 clamped onto the
    limits of ``hand`` (a :class:`~ddgc_bench.hand.model.HandModel`, default the BH8-280), where
    each is at most ``slack`` rad (default :data:`~ddgc_bench.config.DOF_LIMIT_SLACK`) outside
    them; raise :class:`MethodError` naming the first DOF further outside."""
    hand = _hand(hand)
    d = np.asarray(dofs, dtype=np.float64)
    slack = DOF_LIMIT_SLACK if slack is None else float(slack)
    lo, hi = hand.dof_lower, hand.dof_upper
    far = (d < lo - slack) | (d > hi + slack)
    if far.any():
        i, k = np.argwhere(far)[0]
        raise MethodError(f"method '{method}': grasp {i} has {hand.dofs[k].name} = {d[i, k]:.6g} rad, "
                          f"outside the {hand.display_name} limits [{lo[k]:.6g}, {hi[k]:.6g}] by more than "
                          f"{slack:g} rad ({int(far.any(axis=1).sum())} grasps); return DOFs within the limits")
    return np.clip(d, lo, hi)


def check_structure(out: Any, n: int, method: str, hand=None) -> tuple[np.ndarray, np.ndarray, Closing]:
    """The part of :func:`check_output` before the joint limits: ``out`` is a
    :class:`MethodOutput` of at most ``n`` rigid, finite poses ``(m, 4, 4)`` with DOFs ``(m, D)``
    (D = ``hand``'s DOFs) and a known closing; returns ``(world_T_hand, dofs, closing)`` as
    float64 arrays. Raises :class:`MethodError` saying what is wrong."""
    from ddgc_bench.geometry.se3 import is_rigid  # lazy, as the hand model above

    hand = _hand(hand)
    if not isinstance(out, MethodOutput):
        raise MethodError(f"method '{method}' returned {type(out).__name__}, expected MethodOutput")
    T = np.asarray(out.world_T_hand, dtype=np.float64)
    d = np.asarray(out.dofs, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) > n:
        raise MethodError(f"method '{method}': world_T_hand has shape {T.shape}, expected (m, 4, 4) "
                          f"with m <= {n}")
    if d.shape != (len(T), hand.n_dofs):
        raise MethodError(f"method '{method}': dofs has shape {d.shape}, expected ({len(T)}, {hand.n_dofs}) "
                          f"({', '.join(hand.dof_names)} of the {hand.display_name})")
    if not (np.isfinite(T).all() and np.isfinite(d).all()):
        raise MethodError(f"method '{method}': grasps contain NaN or infinite values")
    if len(T) and not is_rigid(T).all():
        raise MethodError(f"method '{method}': world_T_hand holds {int((~is_rigid(T)).sum())} "
                          "non-rigid transforms")
    try:
        closing = Closing(out.closing)
    except ValueError:
        raise MethodError(f"method '{method}': closing {out.closing!r} is not one of "
                          f"{', '.join(c.value for c in Closing)}") from None
    return T, d, closing


def check_output(out: Any, n: int, method: str, hand=None) -> MethodOutput:
    """Validate a method's return value for a request of ``n`` grasps of ``hand`` (a
    :class:`~ddgc_bench.hand.model.HandModel`, default the BH8-280: its DOF count and limits come
    from the model, nothing here is specific to one hand); raise :class:`MethodError` saying
    what is wrong. A method may return fewer than ``n`` (a planner whose best list holds fewer
    unique grasps); the harness charges the missing ones as 0."""
    T, d, closing = check_structure(out, n, method, hand)
    return MethodOutput(T, limit_dofs(d, method, hand=hand), closing, dict(out.info))
