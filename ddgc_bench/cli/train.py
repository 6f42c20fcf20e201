"""``ddgc-bench train``: train a learned grasp generator (DDGC, Multi-FinGAN) on a dataset."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console

from ddgc_bench.cli.checks import dataset_exists
from ddgc_bench.cli.command import Command
from ddgc_bench.cli.progress import Counter
from ddgc_bench.errors import InputError
from ddgc_bench.signals import terminate_as_interrupt

out = Console(soft_wrap=True, highlight=False)


def _check(method: str, data: Path, val_data: Path | None = None, labels: Path | None = None, **_) -> None:
    """The names and paths, before the method's module (torch...) is imported."""
    from ddgc_bench.extras import require
    from ddgc_bench.methods.registry import check_trainable_name

    check_trainable_name(method)
    require("learned", "ddgc-bench train")
    dataset_exists(data, "--data", "--set train")
    if val_data is not None:
        dataset_exists(val_data, "--val-data", "--set train --seed 1")
    if labels is not None and not (labels / "run.json").is_file():
        raise InputError(f"--labels {labels}: no run.json there; pass the --out folder of a "
                         f"`ddgc-bench run` made on {data}")


@click.command("train", cls=Command, precheck=_check)
@click.option("--method", default="ddgc", metavar="NAME",
              help="Trainable method: ddgc or multifingan (or a plug-in whose class declares train_config).")
@click.option("--data", type=click.Path(path_type=Path), required=True,
              help="Training dataset folder made by `ddgc-bench gen` (with grasps).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Checkpoint file; an existing one of the same method is resumed.  "
                   "[default: checkpoints/<method>-<preset>.pt]")
@click.option("--preset", default="cpu-small", metavar="NAME",
              help="cpu-small (small ResNet at 128², minutes on a CPU) or paper (ResNet-50 at 256²).")
@click.option("--epochs", type=click.IntRange(1), default=None,
              help="Total epochs.  [default: the preset's (cpu-small 400, paper 800)]")
@click.option("--max-minutes", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Stop after the first epoch that ends past this wall time.")
@click.option("--device", default="cpu", type=click.Choice(["cpu", "cuda"]), help="Torch device.")
@click.option("--seed", default=0, type=click.IntRange(0), help="Seed of initialisation and sampling.")
@click.option("--threads", default=None, type=click.IntRange(1), help="Torch CPU threads.  [default: torch's]")
@click.option("--restart", is_flag=True, help="Ignore an existing checkpoint at --out (overwrite it).")
@click.option("--val-data", type=click.Path(path_type=Path), default=None,
              help="Held-out dataset scored by the harness during training (as `ddgc-bench run` "
                   "scores it); figures to <out>.val.csv and <out>.val.png, and the best "
                   "validated epoch's checkpoint to <out>.best.pt.")
@click.option("--val-every", type=click.IntRange(1), default=5, show_default=True,
              help="Validate every N epochs (and after the last).")
@click.option("--val-targets", type=click.IntRange(1), default=20, show_default=True,
              help="Validation targets: the first M of --val-data.")
@click.option("--val-grasps", type=click.IntRange(1), default=20, show_default=True,
              help="Grasps per validation target (run seed 0).")
@click.option("--labels", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Learn from the best-scored grasps of a `ddgc-bench run` folder made on --data "
                   "(its stored top grasps with a positive score) instead of the dataset's labels.")
def train(method: str, data: Path, out_path: Path | None, preset: str, epochs: int | None,
          max_minutes: float | None, device: str, seed: int, threads: int | None, restart: bool,
          val_data: Path | None, val_every: int, val_targets: int, val_grasps: int,
          labels: Path | None) -> None:
    """Train METHOD on a dataset; writes the checkpoint after every epoch (Ctrl-C keeps the last
    one, the same command resumes), plus <out>.losses.csv and <out>.losses.png; with --val-data
    also validation figures (top-10 ε, collision-free, below the table) every --val-every
    epochs, in the checkpoint's history and <out>.val.csv / <out>.val.png."""
    from ddgc_bench.methods.registry import model_config
    from ddgc_model.train import Validation, train_model

    cfg = model_config(method, preset)  # through the method registry; not trainable -> one line
    out_path = out_path or Path("checkpoints") / f"{method}-{preset}.pt"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with terminate_as_interrupt(), \
            Counter(f"train {method}:", units={"load": "scenes", "train": "it"}) as bar:
        phase = {"name": None}

        def progress(stage: str, done: int, total: int) -> None:
            if phase["name"] != stage:
                bar.start(stage, total)
                phase["name"], phase["done"] = stage, 0
            bar.advance(done - phase["done"])
            phase["done"] = done

        result = train_model(cfg, data, out_path, epochs=epochs, device=device, seed=seed,
                             max_minutes=max_minutes, resume=not restart, on_progress=progress,
                             threads=threads, labels=labels,
                             val=Validation(str(val_data), val_every, val_targets, val_grasps)
                             if val_data is not None else None)
    last = ", ".join(f"{k} {v:.4g}" for k, v in result.last.items())
    out.print(f"{result.checkpoint}: epochs {result.epochs_before} -> {result.epochs_done}, "
              f"{result.steps} steps, {result.seconds:.1f} s ({result.targets_per_second:.1f} "
              f"targets/s); last epoch: {last}", markup=False)
