"""DDGC and Multi-FinGAN: seconds to sample 10 and 100 grasps per target, and training throughput.

Sampling: for targets of 4-object scenes of a dataset (default ``datasets/egad-val``, level 4),
the wall time of ``method.sample(scene, N, rng)`` (image encoding, seeds, generator, finger
refinement) plus the collision computation the paper's timing includes: the python-fcl check of
the N returned hands against the table and the other objects
(:func:`ddgc_bench.metrics.scene.label_collisions`). One warm-up call per method first (model
load); medians over the targets.

Training: scenes (training targets) per second of :func:`ddgc_model.train.train_model` for a
preset, from a short run (``--train-epochs``) on ``--train-data``; the ``paper`` preset
(ResNet-50 at 256², batch 100) is timed for one epoch over the first ``--paper-scenes`` scenes.

    python benchmarks/bench_models.py [--data datasets/egad-val] [--targets 10] [--threads 2]
        [--train-data datasets/train] [--train-epochs 2] [--presets cpu-small,paper]
        [--paper-scenes 40] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch


def sample_times(method_name: str, data: Path, n_targets: int, checkpoint: str | None) -> dict:
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.metrics.scene import label_collisions, scene_of
    from ddgc_bench.hand.model import dofs_to_joints
    from ddgc_bench.methods import get_method
    from ddgc_bench.methods.conformance import scene_input_from
    from ddgc_bench.objects import get_object_set

    opts = {"checkpoint": checkpoint} if checkpoint else {}
    method = get_method(method_name, **opts)
    times = {10: [], 100: []}
    with open_dataset(data) as ds:
        objset = get_object_set(ds.config.object_set)
        scenes = [ds.scene(i) for i in ds.indices if ds.scene(i, images=False, grasps=False).level == 4][:n_targets]
        for j, sc in enumerate(scenes):
            meshes = [objset.get(o).mesh() for o in sc.object_ids]
            inp = scene_input_from(sc, meshes, target=0)
            if j == 0:
                method.sample(inp, 10, np.random.default_rng(0))  # warm-up: load the model
            others = {f"o{k}": (meshes[k], sc.world_T_object[k]) for k in range(1, sc.level)}
            world = scene_of(others, sc.table.height)
            for n in (10, 100):
                t0 = time.perf_counter()
                out = method.sample(inp, n, np.random.default_rng(j))
                label_collisions(out.world_T_hand, dofs_to_joints(out.dofs), world)
                times[n].append(time.perf_counter() - t0)
    return {f"sample_{n}_s_median": float(np.median(v)) for n, v in times.items()} | {
        "targets": len(times[10])}


def train_throughput(method: str, preset: str, data: Path, epochs: int, scenes: int | None) -> dict:
    from ddgc_bench.methods.registry import model_config
    from ddgc_model.train import train_model

    cfg = model_config(method, preset)
    subset = list(range(scenes)) if scenes else None
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = train_model(cfg, data, Path(tmp) / "ckpt.pt", epochs=epochs, scenes=subset)
        total = time.perf_counter() - t0
    return {"method": method, "preset": preset, "epochs": res.epochs_done, "scenes": scenes,
            "targets_per_s": res.targets_per_second, "seconds_incl_load": total}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("datasets/egad-val"))
    ap.add_argument("--targets", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--methods", default="ddgc,multifingan")
    ap.add_argument("--train-data", type=Path, default=None)
    ap.add_argument("--train-epochs", type=int, default=2)
    ap.add_argument("--presets", default="cpu-small")
    ap.add_argument("--paper-scenes", type=int, default=40,
                    help="train the paper preset on the first K scenes only (its epochs are long on a CPU)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    report: dict = {"threads": args.threads, "sampling": {}, "training": []}
    for m in args.methods.split(","):
        report["sampling"][m] = sample_times(m, args.data, args.targets, None)
        print(m, json.dumps(report["sampling"][m]))
    if args.train_data:
        for m in args.methods.split(","):
            for p in args.presets.split(","):
                epochs = args.train_epochs if p != "paper" else 1
                r = train_throughput(m, p, args.train_data, epochs,
                                     args.paper_scenes if p == "paper" else None)
                report["training"].append(r)
                print(json.dumps(r))
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
