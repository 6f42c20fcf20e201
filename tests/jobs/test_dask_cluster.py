"""gen, run and train's data preparation on a Dask cluster of separate worker processes that share
no cache with this process: each worker has its own HOME, XDG folders, temporary folder and
working directory (:class:`PrivateHome`), so whatever a worker needs must come with its jobs.
Each result is compared with the same job done in this process. The workers share one thing
with this process: numba's folder of compiled kernels (machine code, not data; it only saves
each worker compiling them again).

Also: a worker killed mid-run loses nothing, and workers with more than one thread (or inside
this process) are refused with one line naming the fix.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

distributed = pytest.importorskip("dask.distributed")
pytest.importorskip("ddgc_bench.grasps.canonical")

from ddgc_bench.data import GenConfig, generate_dataset, open_dataset  # noqa: E402
from ddgc_bench.data import build  # noqa: E402
from ddgc_bench.data.verify import verify_dataset  # noqa: E402
from ddgc_bench.errors import InputError  # noqa: E402
from ddgc_bench.jobs.executors import make_executor  # noqa: E402
from ddgc_bench.paths import numba_cache_dir  # noqa: E402
from tests.cli._util import WAIT_S  # noqa: E402
from tests.data._util import dataset_content, manifest_shards  # noqa: E402

GRASPS = {"n_directions": 16, "n_rolls": 2, "standoffs": [0.02], "spreads": [0.0, math.pi / 2]}
CFG = GenConfig(object_set="household", levels=(1, 2), scenes_per_level=2, image_size=32,
                scenes_per_shard=1, grasps=True, grasp_params=GRASPS, seed=4)


class PrivateHome(distributed.WorkerPlugin):
    """On each worker, before its first task: HOME, XDG_*, TMPDIR and the working directory in a
    folder of its own under ``root`` (DDGC_BENCH_HOME / DDGC_BENCH_CACHE unset, so the object
    library and the cache are the worker's own)."""

    def __init__(self, root: str, numba_dir: str) -> None:
        self.root, self.numba_dir = root, numba_dir

    def setup(self, worker) -> None:
        import tempfile

        folder = Path(self.root) / f"worker-{worker.name}"
        for sub in ("home", "cwd", "tmp"):
            (folder / sub).mkdir(parents=True, exist_ok=True)
        for var in ("DDGC_BENCH_HOME", "DDGC_BENCH_CACHE", "XDG_DATA_HOME", "XDG_CACHE_HOME",
                    "XDG_CONFIG_HOME"):
            os.environ.pop(var, None)
        os.environ["HOME"] = str(folder / "home")
        os.environ["TMPDIR"] = tempfile.tempdir = str(folder / "tmp")
        os.environ["NUMBA_CACHE_DIR"] = self.numba_dir
        os.chdir(folder / "cwd")


def _where() -> dict:
    """On a worker: its folders."""
    from ddgc_bench.paths import cache_dir, home_dir

    return {"home": str(home_dir()), "cache": str(cache_dir()), "cwd": os.getcwd(),
            "pid": os.getpid()}


def _canonical_cache_files() -> list[str]:
    """On a worker: the canonical grasp files in its own cache."""
    from ddgc_bench.paths import cache_dir

    return sorted(p.name for p in (cache_dir() / "grasps").rglob("*.npz"))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    root = tmp_path_factory.mktemp("workers")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, worker_dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        client.register_plugin(PrivateHome(str(root), str(numba_cache_dir())))
        yield SimpleNamespace(address=lc.scheduler_address, client=client, root=root)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The reference: the dataset made in this process (canonical grasps made on demand)."""
    path = tmp_path_factory.mktemp("local") / "ds"
    generate_dataset(path, CFG)
    return path


@pytest.fixture
def up_front(monkeypatch):
    """Make every object's canonical grasps first (one job per object), as gen does when the
    scenes will use most of the set, even for this small dataset."""
    real = build._canonical_jobs
    monkeypatch.setattr(build, "_canonical_jobs",
                        lambda m, objset, todo, only=None: real(m, objset, 10**6 if only is None
                                                                else todo, only))


def _canonical_files(path: Path, folder: str = "canonical") -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted((path / folder).glob("*.npz"))}


def _mesh_files(path: Path) -> dict[str, str]:
    return _canonical_files(path, "meshes")


@pytest.mark.slow
def test_gen_on_private_workers_equals_the_local_dataset(cluster, local, tmp_path, up_front):
    where = cluster.client.run(_where)
    assert len({w["home"] for w in where.values()} | {w["cwd"] for w in where.values()}) == 4
    assert all(w["cache"].startswith(str(cluster.root)) for w in where.values())
    cached_before = cluster.client.run(_canonical_cache_files)
    out = tmp_path / "dask"
    summary = generate_dataset(out, CFG, make_executor(scheduler=cluster.address))
    assert "Dask scheduler" in summary.executor and summary.grasp_objects == 16
    assert dataset_content(out) == dataset_content(local)  # every HDF5 dataset and attribute
    # the artifact: byte-identical files, the objects the scenes use, listed with their sha256
    assert _canonical_files(out) == _canonical_files(local) and _canonical_files(out)
    doc, ref = (json.loads((p / "manifest.json").read_text()) for p in (out, local))
    assert doc["canonical"] == ref["canonical"]
    assert {Path(e["file"]).name for e in doc["canonical"].values()} == set(_canonical_files(out))
    # the object meshes came back from the workers: the same files and entries as made here
    assert _mesh_files(out) == _mesh_files(local) and doc["meshes"] == ref["meshes"]
    assert set(doc["meshes"]) == set(doc["canonical"])
    assert verify_dataset(out).ok
    # each object's canonical grasps were computed once on the whole cluster (one canonical job
    # each); the shard jobs got them from the client and computed none
    made = {w: sorted(set(files) - set(cached_before[w]))
            for w, files in cluster.client.run(_canonical_cache_files).items()}
    every = [f for files in made.values() for f in files]
    assert len(every) == len(set(every)) == 16


def _strip(records: list[dict]) -> list[dict]:
    """Records without their wall-clock timings."""
    return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in records]


def _inputs_on_worker() -> list[str]:
    """On a worker: the method input files it was sent (in its own temporary folder)."""
    import tempfile

    return sorted(str(p.relative_to(tempfile.gettempdir()))
                  for p in Path(tempfile.gettempdir()).glob("ddgc-bench-inputs/*/*"))


@pytest.mark.slow
@pytest.mark.parametrize("method", ["random", "ddgc"])
def test_run_on_private_workers_equals_the_local_run(cluster, local, tmp_path, method):
    from ddgc_bench.io import sha256_file
    from ddgc_bench.runner.run import RunConfig, load_records, run_benchmark
    from ddgc_model.method import default_checkpoint

    config = RunConfig(method=method, data=str(local), n_grasps=4, n_timing=2, top_k=2,
                       targets_per_shard=2)
    here = run_benchmark(tmp_path / "here", config)
    there = run_benchmark(tmp_path / "there", config, make_executor(scheduler=cluster.address))
    assert here.n_targets == there.n_targets == 6 and there.shards_done_now == 3
    records = load_records(tmp_path / "there")
    assert all(r["ok"] for r in records)
    assert _strip(records) == _strip(load_records(tmp_path / "here"))
    if method == "ddgc":  # the checkpoint went to the workers as bytes, checked by its sha256
        sha = sha256_file(default_checkpoint("ddgc"))
        sent = {f for files in cluster.client.run(_inputs_on_worker).values() for f in files}
        assert sent == {f"ddgc-bench-inputs/{sha}/ddgc-cpu-small.pt"}


@pytest.mark.slow
def test_clear_on_private_workers_equals_the_local_episodes(cluster, local, tmp_path):
    """``clear`` on workers without the client's disk: each job carries its scene and the
    checkpoint's bytes; the episodes equal this process's, timings aside."""
    from ddgc_bench.runner.clearance import ClearConfig, clear_benchmark, load_episodes

    def content(value):
        if isinstance(value, dict):
            return {k: content(v) for k, v in value.items() if not k.endswith("_s")}
        return [content(v) for v in value] if isinstance(value, list) else value

    config = ClearConfig(method="ddgc", data=str(local), n_grasps=3, n_timing=1, levels=(2,),
                         scenes_per_level=2)
    here = clear_benchmark(tmp_path / "here", config)
    there = clear_benchmark(tmp_path / "there", config, make_executor(scheduler=cluster.address))
    assert here.scenes_done_now == there.scenes_done_now == 2
    episodes = load_episodes(tmp_path / "there")
    assert all(e["ok"] for e in episodes) and all(e["n_attempts"] >= 1 for e in episodes)
    assert content(episodes) == content(load_episodes(tmp_path / "here"))


@pytest.mark.slow
def test_run_command_with_scheduler(cluster, local, tmp_path, capsys):
    """``ddgc-bench run --scheduler``: the command's own path, against the same run here."""
    from ddgc_bench.runner.run import load_records
    from tests.cli._util import run

    argv = ["run", "--method", "random", "--data", str(local), "--grasps", "4", "--top-k", "2",
            "--limit", "3"]
    code, out, err = run([*argv, "--scheduler", cluster.address, "--out", str(tmp_path / "d")], capsys)
    assert code == 0, err
    assert "3 targets scored" in out
    code, _, err = run([*argv, "--workers", "1", "--out", str(tmp_path / "l")], capsys)
    assert code == 0, err
    assert _strip(load_records(tmp_path / "d")) == _strip(load_records(tmp_path / "l"))


def _keep_only_two_objects(name: str, keep: bool) -> None:
    """On a worker: object set ``name`` cut to its first two objects (as on a machine without
    some objects), or back to the real set."""
    from ddgc_bench.data import manifest
    from ddgc_bench.objects import get_object_set
    from ddgc_bench.objects.sets import ObjectSet

    real = get_object_set(name)
    manifest._WORKER_SETS[name] = ObjectSet(name, real.records[:2]) if keep else real


@pytest.mark.slow
def test_a_worker_without_an_object_runs_on_the_stored_meshes_but_cannot_gen(cluster, local, tmp_path):
    """``run`` takes the objects' geometry from the dataset's stored meshes (sent to the workers
    as bytes), so a worker whose object set lacks them scores the same; ``gen`` on it stops with
    one line naming the objects."""
    from ddgc_bench.errors import DataError
    from ddgc_bench.runner.run import RunConfig, load_records, run_benchmark

    config = RunConfig(method="random", data=str(local), n_grasps=2, n_timing=1, top_k=1)
    with open_dataset(local) as ds:
        used = {o for i in ds.indices for o in ds.scene(i, images=False, grasps=False).object_ids}
    assert len(used) > 2  # the workers below lack some of them
    cluster.client.run(_keep_only_two_objects, "household", True)
    try:
        run_benchmark(tmp_path / "r", config, make_executor(scheduler=cluster.address))
        with pytest.raises(DataError) as gen_exc:
            generate_dataset(tmp_path / "g", CFG, make_executor(scheduler=cluster.address))
    finally:
        cluster.client.run(_keep_only_two_objects, "household", False)
    run_benchmark(tmp_path / "here", config)
    assert _strip(load_records(tmp_path / "r")) == _strip(load_records(tmp_path / "here"))
    msg = str(gen_exc.value)
    assert "\n" not in msg and "object set 'household'" in msg
    assert "import the same objects on every worker" in msg
    assert "differs on" in msg and "pyb-household:" in msg


def _items_digest(path: str) -> str:
    """sha256 over every training item of the dataset at ``path`` (epoch 0)."""
    from ddgc_model.config import ddgc_config
    from ddgc_model.data import SceneGraspDataset

    cfg = ddgc_config(image_size=32, object_points=64)
    ds = SceneGraspDataset(path, cfg, seed=3)
    h = hashlib.sha256(json.dumps(ds.type_spreads.tolist()).encode())
    for i in range(len(ds)):
        for key, value in sorted(ds[i].items()):
            a = np.ascontiguousarray(value.numpy())
            h.update(f"{key}{a.dtype}{a.shape}".encode() + a.tobytes())
    return f"{len(ds)} items {h.hexdigest()}"


def _items_on_a_fresh_worker(files: dict[str, bytes]) -> str:
    """On a worker: the dataset materialised from ``files`` in a new folder, with a new, empty
    cache, then :func:`_items_digest`."""
    import tempfile

    root = Path(tempfile.mkdtemp())
    for rel, data in files.items():
        (root / "ds" / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / "ds" / rel).write_bytes(data)
    os.environ["DDGC_BENCH_CACHE"] = str(root / "cache")
    try:
        return _items_digest(str(root / "ds"))
    finally:
        os.environ.pop("DDGC_BENCH_CACHE")


@pytest.mark.slow
def test_train_data_preparation_needs_only_the_dataset_folder(cluster, local):
    """Training runs in one process; what it prepares (every item: image, grasps, object samples)
    comes from the dataset folder alone (its stored meshes): on a worker with an empty cache of
    its own and a copy of the folder, the items are the same as here."""
    files = {str(p.relative_to(local)): p.read_bytes() for p in local.rglob("*") if p.is_file()}
    assert any(f.startswith("canonical/") for f in files) and any(f.startswith("meshes/") for f in files)
    there = cluster.client.submit(_items_on_a_fresh_worker, files, pure=False).result()
    assert there == _items_digest(str(local)) and not there.startswith("0 items")


@pytest.mark.slow
def test_a_worker_killed_mid_gen_loses_nothing(cluster, local, tmp_path, up_front):
    out = tmp_path / "killed"
    killed: dict[str, int] = {}
    stop = threading.Event()

    def kill_a_busy_worker() -> None:
        """Once a shard is written and a shard job runs on a worker, SIGKILL that worker."""
        deadline = time.monotonic() + WAIT_S
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                started = any(s["sha256"] for s in manifest_shards(out))
            except (OSError, ValueError):
                started = False
            busy = sorted(w for w, keys in cluster.client.processing().items()
                          if any("make_shard" in str(k) or "_dask_unit" in str(k) for k in keys))
            if started and busy:
                pid = cluster.client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed[busy[0]] = pid
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
    killer.start()
    try:
        summary = generate_dataset(out, CFG, make_executor(scheduler=cluster.address))
    finally:
        stop.set()
        killer.join(timeout=30)
    assert killed, "no worker was killed while a shard job ran"
    assert sorted(summary.made) == [0, 1, 2, 3] and not summary.skipped
    assert dataset_content(out) == dataset_content(local)
    assert _canonical_files(out) == _canonical_files(local)
    assert verify_dataset(out).ok


def test_a_worker_with_two_threads_is_refused():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=None, worker_dashboard_address=None) as lc:
        with pytest.raises(InputError) as exc:
            with make_executor(scheduler=lc.scheduler_address):
                pass
        worker = next(iter(lc.workers.values())).worker_address
    msg = str(exc.value)
    assert "\n" not in msg and worker in msg and "2 threads" in msg
    assert "dask worker" in msg and "--nthreads 1" in msg


def _negate(x: int) -> int:
    return -x


def test_a_worker_inside_this_process_is_refused():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as lc:
        with pytest.raises(InputError) as exc:
            with make_executor(scheduler=lc.scheduler_address) as ex:
                list(ex.run(_negate, [1]))
    assert "inside the client's process" in str(exc.value) and "--nthreads 1" in str(exc.value)
