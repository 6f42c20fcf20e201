"""Training of DDGC and Multi-FinGAN (fact sheet §3–§4), resumable.

Each iteration takes one batch of (scene, target, real grasp) items: the encoder features are
computed once; the critic takes a WGAN-GP step on real vs generated grasps every iteration; every
``n_critic``-th iteration the generator (with encoder and, for Multi-FinGAN, the grasp-type head)
takes a step on ``w_disc·(−D(fake)) + w_cont·contact + w_coll·collision + w_orient·orientation +
w_plane·plane (+ w_cls·type BCE)``, the geometric losses evaluated on the hand after the finger
refinement. Input rotations are the real grasp's rotation perturbed by
``exp(N(0, seed_rotation_std²))``; the translation seed is the target's centre.

A checkpoint (model, optimisers, epoch, loss history, RNG state) is written atomically after
every epoch, so Ctrl-C or a kill loses at most the epoch in progress and the same command
resumes; the loss history goes to ``<out>.losses.csv`` and ``<out>.losses.png``.
"""

from __future__ import annotations

import csv
import io
import logging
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
from ddgc_model.geometry import PosedHand, axis_angle_to_matrix, pose_matrix
from ddgc_model.networks import GraspModel, critic_input
from ddgc_model.refinement import FingerRefinement

log = logging.getLogger(__name__)

__all__ = ["TrainResult", "train_model", "generator_losses", "LOSS_COLUMNS"]

LOSS_COLUMNS = ("epoch", "step", "seconds", "D_loss", "wasserstein", "D_gp", "G_adv", "contact",
                "collision", "orientation", "plane", "classification", "G_total")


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


def generator_losses(model: GraspModel, posed: PosedHand, refine: FingerRefinement, batch: dict,
                     features: torch.Tensor, type_logits, R0: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """The generator step's total loss for one batch and its parts (unweighted, floats)."""
    cfg, w = model.cfg, model.cfg.weights
    types = batch["gtype"] if cfg.n_types else None
    R, spread, T = model.generate(features, R0, batch["centre"], types)
    pose = pose_matrix(R, T)
    B, K, P, _ = batch["obj_points"].shape
    scene_pts = batch["obj_points"].reshape(B, K * P, 3)
    dofs, _ = refine(pose, spread, scene_pts)
    pts = posed.all_points(pose, dofs)
    tgt = L.target_points(batch["obj_points"], batch["target"])
    parts = {
        "G_adv": -model.critic(critic_input(R, spread, T, batch["centre"])).mean(),
        "contact": L.contact_loss(pts["contact" if cfg.contact_palm else "finger_contact"], tgt,
                                  w.contact_dead_zone),
        "collision": L.collision_loss(pts["surface"], posed.surface_area_mm2, batch["obj_points"],
                                      batch["obj_normals"], batch["obj_valid"]),
        "orientation": L.orientation_loss(pose, batch["centre"], posed.approach),
        "plane": L.plane_loss(pts["surface"], batch["table_height"]),
    }
    total = (w.disc * parts["G_adv"] + w.contact * parts["contact"] + w.collision * parts["collision"]
             + w.orientation * parts["orientation"] + w.plane * parts["plane"])
    if cfg.n_types:
        parts["classification"] = torch.nn.functional.binary_cross_entropy_with_logits(
            type_logits, batch["type_hot"])
        total = total + w.classification * parts["classification"]
    return total, {k: v.item() for k, v in parts.items()}


def _seed_rotations(R: torch.Tensor, std: float, gen: torch.Generator) -> torch.Tensor:
    noise = torch.randn(R.shape[0], 3, generator=gen, dtype=R.dtype) * std
    return R @ axis_angle_to_matrix(noise)


def _write_curves(out: Path, history: list[dict]) -> None:
    from ddgc_bench.io import atomic_write_bytes, atomic_write_text

    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=LOSS_COLUMNS, extrasaction="ignore")
    wr.writeheader()
    for row in history:
        wr.writerow({k: row.get(k, "") for k in LOSS_COLUMNS})
    atomic_write_text(out.with_suffix(".losses.csv"), buf.getvalue())
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # the CSV is the record; the plot is a convenience
        return
    keys = [k for k in ("wasserstein", "contact", "collision", "orientation", "plane", "classification")
            if any(k in r for r in history)]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.8))
    ep = [r["epoch"] for r in history]
    for ax, k in zip(np.atleast_1d(axes), keys):
        ax.plot(ep, [r.get(k, np.nan) for r in history])
        ax.set_title(k)
        ax.set_xlabel("epoch")
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(out.with_suffix(".losses.png"), png.getvalue())


def _model_state(model: GraspModel) -> dict:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def train_model(cfg: ModelConfig, data: str | os.PathLike, out: str | os.PathLike, *, epochs: int | None = None,
                device: str = "cpu", seed: int = 0, max_minutes: float | None = None,
                resume: bool = True, on_progress: Callable[[str, int, int], None] | None = None,
                threads: int | None = None, scenes: list[int] | None = None) -> TrainResult:
    """Train (or resume training) a model of ``cfg`` on dataset ``data`` into checkpoint ``out``.

    epochs: total epochs (default ``cfg.epochs``); max_minutes: stop after the first epoch that
    ends past this wall time (the checkpoint is complete); resume: continue from ``out`` when it
    holds a checkpoint of the same method (its config wins, except the number of epochs).
    on_progress(stage, done, total): stage ``"load"`` (scenes) or ``"train"`` (iterations).
    scenes: train on these dataset indices only (default: all).
    The checkpoint is locked for the call (``<out>.lock``; LockError when another process
    trains into it).
    """
    from ddgc_bench.lock import file_lock

    if device != "cpu" and not torch.cuda.is_available():
        raise InputError(f"--device {device}: CUDA is not available on this machine; use --device cpu")
    with file_lock(out, "train"):  # <out>.lock; LockError when another process trains into out
        return _train_model(cfg, data, out, epochs=epochs, device=device, seed=seed,
                            max_minutes=max_minutes, resume=resume, on_progress=on_progress,
                            threads=threads, scenes=scenes)


def _train_model(cfg: ModelConfig, data: str | os.PathLike, out: str | os.PathLike, *,
                 epochs: int | None, device: str, seed: int, max_minutes: float | None,
                 resume: bool, on_progress: Callable[[str, int, int], None] | None,
                 threads: int | None, scenes: list[int] | None) -> TrainResult:
    from ddgc_model.data import SceneGraspDataset

    if threads:
        torch.set_num_threads(int(threads))
    out = Path(out)
    state = None
    if resume and out.exists():
        state = load_checkpoint(out, cfg.method)
        cfg = state["config"]
        log.info("%s: resuming at epoch %d", out, state["train"].get("epoch", 0))
    total_epochs = int(epochs if epochs is not None else cfg.epochs)
    dataset = SceneGraspDataset(data, cfg, seed=seed, scenes=scenes,
                                progress=(lambda d, t: on_progress("load", d, t)) if on_progress else None)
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
    info = {"data": str(Path(data).resolve()), "seed": seed, "n_items": len(dataset)}
    t_start = time.perf_counter()
    seconds_before = float(history[-1]["seconds"]) if history else 0.0
    # the encoder's batch norm cannot train on one item: a last batch of one is left out
    n_iter = len(dataset) // cfg.batch_size + int(len(dataset) % cfg.batch_size > 1 or len(dataset) == 1)
    last: dict = {}
    for epoch in range(epoch0, total_epochs):
        dataset.set_epoch(epoch)
        order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(seed * 100003 + epoch))
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        model.train()
        for it in range(n_iter):
            idx = order[it * cfg.batch_size:(it + 1) * cfg.batch_size].tolist()
            batch = torch.utils.data.default_collate([dataset[i] for i in idx])
            batch = {k: v.to(device) for k, v in batch.items()}
            features, type_logits = model.encode(batch["image"])
            R0 = _seed_rotations(batch["R"], cfg.seed_rotation_std, gen).to(device)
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
            if step % cfg.n_critic == 0:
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
        save_checkpoint(out, cfg, _model_state(model),
                        optim_state={"generator": opt_g.state_dict(), "critic": opt_d.state_dict()},
                        train_state={"epoch": epoch + 1, "step": step, "history": history,
                                     "rng": gen.get_state()}, info=info)
        _write_curves(out, history)
        log.info("epoch %d/%d: %s", epoch + 1, total_epochs, {k: round(v, 4) for k, v in last.items()})
        if max_minutes is not None and (time.perf_counter() - t_start) > 60.0 * max_minutes:
            log.info("stopping after %.1f min (--max-minutes %s)", (time.perf_counter() - t_start) / 60, max_minutes)
            break
    done = len(history) and history[-1]["epoch"]
    secs = time.perf_counter() - t_start
    n_new = max(0, int(done) - epoch0)
    return TrainResult(out, int(done), epoch0, step, secs,
                       (n_new * len(dataset) / secs) if secs > 0 and n_new else 0.0, last)
