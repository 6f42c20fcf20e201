"""Training of DDGC and Multi-FinGAN (``docs/reference/ddgc-and-multifingan.md`` §3–§4), resumable.

Each iteration takes one batch of (scene, target, real grasp) items: the encoder features are
computed once; the critic takes a WGAN-GP step on real vs generated grasps every iteration; every
``n_critic``-th iteration the generator (with encoder and, for Multi-FinGAN, the grasp-type head)
takes a step on ``w_disc·(−D(fake)) + w_cont·contact + w_coll·collision + w_orient·orientation +
w_plane·plane (+ w_cls·type BCE)``, the geometric losses evaluated on the hand after the finger
refinement (with ``plane_sweep_steps`` the plane loss also on the open hand and the closing
sweep). Input rotations are drawn as at inference (``seed_mode="test"``:
:func:`~ddgc_model.frames.downward_seeds`) or are the real grasp's rotation perturbed by
``exp(N(0, seed_rotation_std²))`` (``"gt-noise"``); the translation seed is the target's centre.
Everything is in the network frame of the dataset (:class:`~ddgc_model.data.SceneGraspDataset`).
Iterations without a generator step compute the image features without gradients.

With ``val_data`` a held-out dataset is scored by the harness every ``val_every`` epochs
(:mod:`ddgc_model.validation`); the figures join the epoch's history row and go to
``<out>.val.csv`` / ``<out>.val.png``.

A checkpoint (model, optimisers, epoch, loss history, RNG state) is written atomically after
every epoch, so Ctrl-C or a kill loses at most the epoch in progress and the same command
resumes; the loss history goes to ``<out>.losses.csv`` and ``<out>.losses.png``.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ddgc_bench.errors import DataError, InputError
from ddgc_model import losses as L
from ddgc_model.checkpoint import load_checkpoint, save_checkpoint
from ddgc_model.config import ModelConfig
from ddgc_model.curves import plot_columns, write_columns_csv
from ddgc_model.frames import downward_seeds
from ddgc_model.geometry import PosedHand, axis_angle_to_matrix, pose_matrix
from ddgc_model.networks import GraspModel, critic_input
from ddgc_model.refinement import TABLE_CONTACT, FingerRefinement

log = logging.getLogger(__name__)

__all__ = ["TrainResult", "Validation", "train_model", "best_path", "generator_losses", "training_refinement", "training_seeds", "sweep_dofs",
           "LOSS_COLUMNS"]

LOSS_COLUMNS = ("epoch", "step", "seconds", "D_loss", "wasserstein", "D_gp", "G_adv", "contact",
                "collision", "orientation", "plane", "classification", "G_total")


@dataclass(frozen=True)
class Validation:
    """Held-out scoring during training: dataset ``data``, every ``every`` epochs (and after
    the last), the first ``targets`` targets, ``grasps`` grasps each, run seed ``seed``."""

    data: str
    every: int = 5
    targets: int = 20
    grasps: int = 20
    seed: int = 0


@dataclass
class TrainResult:
    """What a call to :func:`train_model` did."""

    checkpoint: Path
    epochs_done: int
    epochs_before: int
    steps: int
    seconds: float
    targets_per_second: float
    last: dict


def training_refinement(refine: FingerRefinement, cfg: ModelConfig, pose: torch.Tensor, spread: torch.Tensor,
                        scene_pts: torch.Tensor, table_height: torch.Tensor) -> torch.Tensor:
    """The refined DOFs ``(B, 4)`` the training losses see for hands ``pose (B, 4, 4)``, ``spread
    (B,)`` over ``scene_pts (B, M, 3)``: with ``cfg.refine_table`` each finger also stops at the
    table top ``table_height (B,)`` as at inference (``method._refine_aware``), so the losses see
    the hand the harness will close, not fingers that reach the object through the table."""
    table = table_height - cfg.touch_distance + TABLE_CONTACT if cfg.refine_table else None
    return refine(pose, spread, scene_pts, table)[0]


def generator_losses(model: GraspModel, posed: PosedHand, refine: FingerRefinement, batch: dict,
                     features: torch.Tensor, type_logits, R0: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """The generator step's total loss for one batch and its parts (unweighted, floats)."""
    cfg, w = model.cfg, model.cfg.weights
    types = batch["gtype"] if cfg.n_types else None
    R, spread, T = model.generate(features, R0, batch["centre"], types)
    pose = pose_matrix(R, T)
    B, K, P, _ = batch["obj_points"].shape
    scene_pts = batch["obj_points"].reshape(B, K * P, 3)
    dofs = training_refinement(refine, cfg, pose, spread, scene_pts, batch["table_height"])
    pts = posed.all_points(pose, dofs)
    tgt = L.target_points(batch["obj_points"], batch["target"])
    parts = {
        "G_adv": -model.critic(critic_input(R, spread, T, batch["centre"])).mean(),
        "contact": L.contact_loss(pts["contact" if cfg.contact_palm else "finger_contact"], tgt,
                                  w.contact_dead_zone),
        "collision": L.scene_collision_loss(cfg.collision_mode, pts["surface"], posed.surface_area_mm2, batch),
        "orientation": L.orientation_loss(pose, batch["centre"], posed.approach),
        "plane": _plane_loss(posed, pose, dofs, pts["surface"], batch["table_height"],
                             cfg.plane_sweep_steps if w.plane else 0),
    }
    total = (w.disc * parts["G_adv"] + w.contact * parts["contact"] + w.collision * parts["collision"]
             + w.orientation * parts["orientation"] + w.plane * parts["plane"])
    if cfg.n_types:
        parts["classification"] = torch.nn.functional.binary_cross_entropy_with_logits(
            type_logits, batch["type_hot"])
        total = total + w.classification * parts["classification"]
    return total, {k: v.item() for k, v in parts.items()}


def sweep_dofs(dofs: torch.Tensor, finger_dof, u: float) -> torch.Tensor:
    """``dofs (B, 4)`` with the flexions of ``finger_dof`` scaled by ``u`` (0 = open hand,
    1 = as given); the spread is kept (with its gradient)."""
    scale = torch.ones(dofs.shape[1], dtype=dofs.dtype, device=dofs.device)
    scale[list(finger_dof)] = u
    return dofs * scale


def _plane_loss(posed: PosedHand, pose: torch.Tensor, dofs: torch.Tensor, surface: torch.Tensor,
                table_height: torch.Tensor, sweep_steps: int) -> torch.Tensor:
    """The plane loss on the refined hand ``surface (B, H, 3)``; with ``sweep_steps`` > 0 the mean
    of it over the open hand, ``sweep_steps`` flexions evenly between open and refined ``dofs
    (B, 4)``, and the refined hand (so the whole approach and closing stay above the table)."""
    if sweep_steps <= 0:
        return L.plane_loss(surface, table_height)
    us = np.linspace(0.0, 1.0, int(sweep_steps) + 2)[:-1]
    parts = [L.plane_loss(posed.points(pose, sweep_dofs(dofs, posed.sets.finger_dof, float(u))),
                          table_height) for u in us]
    return torch.stack(parts + [L.plane_loss(surface, table_height)]).mean()


def training_seeds(cfg: ModelConfig, R: torch.Tensor, gen: torch.Generator, key: tuple[int, ...]) -> torch.Tensor:
    """Input rotations ``(B, 3, 3)`` for a batch whose real grasps have rotations ``R (B, 3, 3)``:
    ``seed_mode="test"``: drawn as at inference (:func:`~ddgc_model.frames.downward_seeds` on the
    ``train_seed_cone_deg`` cap, from ``SeedSequence(key)``, e.g. (seed, epoch, iteration), so a
    resumed training draws the same); ``"gt-noise"``: ``R · exp(N(0, seed_rotation_std²))`` from
    ``gen``."""
    if cfg.seed_mode == "test":
        rng = np.random.default_rng(np.random.SeedSequence(key))
        return torch.as_tensor(downward_seeds(R.shape[0], cfg.train_seed_cone_deg, rng), dtype=R.dtype)
    noise = torch.randn(R.shape[0], 3, generator=gen, dtype=R.dtype) * cfg.seed_rotation_std
    return R @ axis_angle_to_matrix(noise)


def _write_curves(out: Path, history: list[dict]) -> None:
    write_columns_csv(out.with_suffix(".losses.csv"), LOSS_COLUMNS, history)
    keys = [k for k in ("wasserstein", "contact", "collision", "orientation", "plane", "classification")
            if any(k in r for r in history)]
    plot_columns(out.with_suffix(".losses.png"), history, [(k, k) for k in keys])


def best_path(out: str | os.PathLike) -> Path:
    """Where training keeps the checkpoint of its best validation epoch: ``<out>.best.pt``."""
    out = Path(out)
    return out.with_name(out.stem + ".best" + out.suffix)


def _keep_if_best(out: Path, history: list[dict]) -> None:
    """Copy the checkpoint just validated to :func:`best_path` when its validation top-10 ε is
    the highest so far (ties keep the earlier epoch): the validation curve of a GAN rises and
    falls (issue #16), so the last epoch is not the one to ship."""
    from ddgc_bench.io import atomic_write_bytes

    scored = [h for h in history if isinstance(h.get("val_top10_epsilon"), float)
              and math.isfinite(h["val_top10_epsilon"])]
    if not scored or scored[-1] is not history[-1]:
        return
    if all(h["val_top10_epsilon"] < history[-1]["val_top10_epsilon"] for h in scored[:-1]):
        atomic_write_bytes(best_path(out), out.read_bytes())
        log.info("epoch %d is the best validated so far (top-10 ε %.4f): %s", history[-1]["epoch"],
                 history[-1]["val_top10_epsilon"], best_path(out))


def _model_state(model: GraspModel) -> dict:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def train_model(cfg: ModelConfig, data: str | os.PathLike, out: str | os.PathLike, *, epochs: int | None = None,
                device: str = "cpu", seed: int = 0, max_minutes: float | None = None,
                resume: bool = True, on_progress: Callable[[str, int, int], None] | None = None,
                threads: int | None = None, scenes: list[int] | None = None,
                val: Validation | None = None, labels: str | os.PathLike | None = None) -> TrainResult:
    """Train (or resume training) a model of ``cfg`` on dataset ``data`` into checkpoint ``out``.

    epochs: total epochs (default ``cfg.epochs``); max_minutes: stop after the first epoch that
    ends past this wall time (the checkpoint is complete); resume: continue from ``out`` when it
    holds a checkpoint of the same method (its config wins, except the number of epochs).
    on_progress(stage, done, total): stage ``"load"`` (scenes) or ``"train"`` (iterations).
    scenes: train on these dataset indices only (default: all). val: score a held-out dataset
    by the harness every few epochs (:class:`Validation`). labels: a ``ddgc-bench run`` folder
    made on ``data`` whose best-scored grasps are the labels (:mod:`ddgc_model.run_labels`);
    a resumed training must name the same run (its sha256 is recorded in the checkpoint).
    The checkpoint is locked for the call (``<out>.lock``; LockError when another process
    trains into it).
    """
    from ddgc_bench.lock import file_lock

    if device != "cpu" and not torch.cuda.is_available():
        raise InputError(f"--device {device}: CUDA is not available on this machine; use --device cpu")
    with file_lock(out, "train"):  # <out>.lock; LockError when another process trains into out
        return _train_model(cfg, data, out, epochs=epochs, device=device, seed=seed,
                            max_minutes=max_minutes, resume=resume, on_progress=on_progress,
                            threads=threads, scenes=scenes, val=val, labels=labels)


def _train_model(cfg: ModelConfig, data: str | os.PathLike, out: str | os.PathLike, *,
                 epochs: int | None, device: str, seed: int, max_minutes: float | None,
                 resume: bool, on_progress: Callable[[str, int, int], None] | None,
                 threads: int | None, scenes: list[int] | None, val: Validation | None,
                 labels: str | os.PathLike | None = None) -> TrainResult:
    from ddgc_model.data import SceneGraspDataset
    from ddgc_model.run_labels import labels_digest, run_labels

    if threads:
        torch.set_num_threads(int(threads))
    out = Path(out)
    state = None
    if resume and out.exists():
        state = load_checkpoint(out, cfg.method)
        cfg = state["config"]
        log.info("%s: resuming at epoch %d", out, state["train"].get("epoch", 0))
    label_info = {} if labels is None else {"labels": str(Path(labels).resolve()),
                                            "labels_sha256": labels_digest(labels)}
    if state is not None and (state.get("info") or {}).get("labels_sha256") != label_info.get("labels_sha256"):
        was = (state.get("info") or {}).get("labels") or "the dataset's own labels"
        raise InputError(f"{out}: was trained on {was}, not on "
                         f"{label_info.get('labels') or 'the dataset labels'}; "
                         "train into a new --out (or pass --restart)")
    total_epochs = int(epochs if epochs is not None else cfg.epochs)
    dataset = SceneGraspDataset(data, cfg, seed=seed, scenes=scenes,
                                progress=(lambda d, t: on_progress("load", d, t)) if on_progress else None,
                                labels=run_labels(labels) if labels is not None else None,
                                labels_run=None if labels is None else str(labels))
    if cfg.n_types and not cfg.type_dofs:
        cfg = cfg.replace(n_types=len(dataset.type_spreads),
                          type_spreads=tuple(float(s) for s in dataset.type_spreads),
                          type_dofs=tuple(tuple(float(v) for v in r) for r in dataset.type_dofs))
    elif cfg.n_types and len(cfg.type_spreads) != len(dataset.type_spreads):
        raise DataError(f"{data}: holds {len(dataset.type_spreads)} grasp types, the checkpoint "
                        f"{out} was trained with {len(cfg.type_spreads)}; train into a new --out")
    torch.manual_seed(seed)
    model = GraspModel(cfg).to(device)
    posed = PosedHand(device=device, dtype=torch.float32)
    refine = FingerRefinement(posed, cfg.touch_distance, cfg.sweep_steps)
    opt_g = torch.optim.Adam(model.generator_parameters(), lr=cfg.lr, betas=cfg.betas)
    opt_d = torch.optim.Adam(model.critic.parameters(), lr=cfg.lr, betas=cfg.betas)
    history: list[dict] = []
    epoch0, step = 0, 0
    gen = torch.Generator().manual_seed(seed)
    if state is not None:
        model.load_state_dict(state["model"])
        if state["optim"]:
            opt_g.load_state_dict(state["optim"]["generator"])
            opt_d.load_state_dict(state["optim"]["critic"])
        epoch0 = int(state["train"].get("epoch", 0))
        step = int(state["train"].get("step", 0))
        history = list(state["train"].get("history", []))
        if "rng" in state["train"]:
            gen.set_state(state["train"]["rng"])
    info = {"data": str(Path(data).resolve()), "seed": seed, "n_items": len(dataset), **label_info,
            **({"val_data": str(Path(val.data).resolve())} if val is not None else {})}
    t_start = time.perf_counter()
    seconds_before = float(history[-1]["seconds"]) if history else 0.0
    # the encoder's batch norm cannot train on one item: a last batch of one is left out
    n_iter = len(dataset) // cfg.batch_size + int(len(dataset) % cfg.batch_size > 1 or len(dataset) == 1)
    last: dict = {}

    def save(done: int, steps: int) -> None:
        save_checkpoint(out, cfg, _model_state(model),
                        optim_state={"generator": opt_g.state_dict(), "critic": opt_d.state_dict()},
                        train_state={"epoch": done, "step": steps, "history": history,
                                     "rng": gen.get_state()}, info=info)

    for epoch in range(epoch0, total_epochs):
        dataset.set_epoch(epoch)
        order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(seed * 100003 + epoch))
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        model.train()
        for it in range(n_iter):
            idx = order[it * cfg.batch_size:(it + 1) * cfg.batch_size].tolist()
            if len(idx) == 1:  # batch norm needs two samples: repeat the epoch's first item
                idx.append(int(order[0]))
            batch = torch.utils.data.default_collate([dataset[i] for i in idx])
            batch = {k: v.to(device) for k, v in batch.items()}
            g_step = step % cfg.n_critic == 0
            with torch.set_grad_enabled(g_step):  # the critic step needs no encoder gradients
                features, type_logits = model.encode(batch["image"])
            R0 = training_seeds(cfg, batch["R"], gen, (seed, epoch, it)).to(device)
            types = batch["gtype"] if cfg.n_types else None
            # critic step (generator output detached)
            with torch.no_grad():
                Rf, sf, Tf = model.generate(features.detach(), R0, batch["centre"], types)
            real = critic_input(batch["R"], batch["spread"], batch["T"], batch["centre"])
            fake = critic_input(Rf, sf, Tf, batch["centre"])
            d_loss, d_parts = L.critic_loss(model.critic, real, fake, cfg.weights.gp, gen)
            opt_d.zero_grad(set_to_none=True)
            d_loss.backward()
            opt_d.step()
            parts = {"D_loss": d_loss.item(), **d_parts}
            if g_step:
                for p in model.critic.parameters():
                    p.requires_grad_(False)
                g_loss, g_parts = generator_losses(model, posed, refine, batch, features, type_logits, R0)
                opt_g.zero_grad(set_to_none=True)
                g_loss.backward()
                opt_g.step()
                for p in model.critic.parameters():
                    p.requires_grad_(True)
                parts.update(g_parts, G_total=g_loss.item())
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v
                counts[k] = counts.get(k, 0) + 1
            step += 1
            if on_progress:
                on_progress("train", (epoch - epoch0) * n_iter + it + 1, (total_epochs - epoch0) * n_iter)
        last = {k: sums[k] / counts[k] for k in sums}
        elapsed = seconds_before + time.perf_counter() - t_start
        history.append({"epoch": epoch + 1, "step": step, "seconds": round(elapsed, 2),
                        **{k: round(v, 6) for k, v in last.items()}})
        save(epoch + 1, step)
        stop = max_minutes is not None and (time.perf_counter() - t_start) > 60.0 * max_minutes
        if val is not None and ((epoch + 1) % val.every == 0 or epoch + 1 == total_epochs or stop):
            from ddgc_model.validation import validate_checkpoint, write_validation

            figures = validate_checkpoint(out, cfg.method, val.data, targets=val.targets,
                                          grasps=val.grasps, seed=val.seed, threads=threads)
            history[-1].update({k: (round(v, 6) if isinstance(v, float) else v) for k, v in figures.items()})
            log.info("epoch %d validation: %s", epoch + 1, figures)
            save(epoch + 1, step)  # the same weights, the history with the figures
            write_validation(out, history)
            _keep_if_best(out, history)
        _write_curves(out, history)
        log.info("epoch %d/%d: %s", epoch + 1, total_epochs, {k: round(v, 4) for k, v in last.items()})
        if stop:
            log.info("stopping after %.1f min (--max-minutes %s)", (time.perf_counter() - t_start) / 60, max_minutes)
            break
    done = len(history) and history[-1]["epoch"]
    secs = time.perf_counter() - t_start
    n_new = max(0, int(done) - epoch0)
    return TrainResult(out, int(done), epoch0, step, secs,
                       (n_new * len(dataset) / secs) if secs > 0 and n_new else 0.0, last)
