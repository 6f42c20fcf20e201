"""``ddgc-bench clear``: the paper's clearance protocol (its Table II) in simulation, resumably.

Per scene (an *episode*), until the scene is empty or the budget (``budget_factor`` × objects,
rounded up; the paper's 2 × 4 = 8) is spent, one **attempt**:

1. **observe**: the current scene: the dataset's own images while no object is removed, else
   the scene rendered again without the removed objects (:func:`~ddgc_bench.scenes.generate.
   render_view`: the same camera, table and looks that generation drew, recovered from the
   scene's seed; re-rendering the full scene reproduces the stored images bit for bit);
2. **ask**: for every remaining object, a :class:`~ddgc_bench.methods.contract.SceneInput` of
   the remaining objects with that object as the target, and ``n_grasps`` grasps from the method
   (the interface of ``run``; nothing new for a plug-in);
3. **score**: each object's grasps by the harness exactly as ``run`` scores them
   (:func:`~ddgc_bench.runner.evaluate.score_grasps`: closing, collision rejection, ε);
4. **choose**: of all collision-free grasps on all remaining objects, the one of highest ε
   (no force closure counts as ε −1, so such a grasp is chosen only when no collision-free
   grasp has force closure); ties go to the object first in the scene's order, then to the
   harness's rank (the method's order). The method's own ranking is not part of the contract,
   so it is not used. No collision-free grasp at all: the attempt fails as
   ``no_feasible_grasp``, nothing is executed (it still spends one of the budget);
5. **execute** the chosen grasp in the dynamic simulation
   (:func:`ddgc_bench.sim.execution.execute_grasp`): approach, close, lift, hold, shake;
6. **reset** as the paper's experimenters did ("if an object in the scene was accidentally moved
   or dropped, it was manually reset to its original pose"): every non-target object back to its
   pose (its disturbance is recorded), the target too when the grasp failed; a successful target
   is removed. Objects never rest on each other (generation keeps a clearance between them), so
   removing one leaves the others where they were and nothing is settled again.

Every attempt's randomness derives from ``(seed, scene index, attempt)``: one stream per object
of the scene (by its index in the scene, whether or not it remains), one for the timed request,
one for the physics; never from worker order, so the same seed gives the same episodes whatever
``--workers``.

**Definitions** (per method): *clearance rate* = objects removed / objects of the scene, per
scene, then the mean over scenes; *grasp success rate* = successful attempts / attempts, over
all attempts of all scenes (an attempt without a feasible grasp, or whose method call failed,
counts as a failed attempt); *time per attempt* = the wall time of one attempt (all requests,
scoring, the physics); *grasp sampling for 10 grasps* = the method's time for a request of
``n_timing`` grasps on the first remaining object, once per attempt, as ``run`` times its
targets: that object's own request when ``n_grasps == n_timing`` (the same call: an extra one
would only add the method's time again), else one timed extra request.

A clear folder holds ``clear.json`` (config, versions, git commit, dataset provenance, one entry
per scene with the sha256 of its finished file) and one ``scene-<i>.json`` per scene (the
episode and its attempts), written through :mod:`ddgc_bench.jobs.ledger` as ``run`` writes its
shards: after Ctrl-C or kill -9 the same command redoes only the scenes not finished, and a
folder holding another configuration is refused.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ddgc_bench.config import DEFAULT_QUALITY
from ddgc_bench.errors import DataError, InputError
from ddgc_bench.io import atomic_write_bytes, atomic_write_text, check_writable
from ddgc_bench.jobs.ledger import adopt_finished, commit_unit, read_document, read_units

log = logging.getLogger(__name__)

CLEAR_SCHEMA = "ddgc-bench-clear"
CLEAR_SCHEMA_VERSION = 1
CLEAR_FILE = "clear.json"

#: an attempt that executed nothing: no collision-free grasp on any remaining object
NO_FEASIBLE_GRASP = "no_feasible_grasp"
#: an attempt that executed nothing: the method failed on every remaining object
METHOD_ERROR = "method_error"
#: qualities the protocol can rank by (it ranks by ε; ``paper-code`` ranks by another value)
CLEAR_QUALITIES = ("exact", "graspit")


@dataclass(frozen=True)
class ClearConfig:
    """What a clearance run is a function of (any change needs a new output folder)."""

    method: str
    data: str
    method_options: dict = field(default_factory=dict)
    n_grasps: int = 100
    n_timing: int = 10
    budget_factor: float = 2.0
    #: scene levels (objects per scene) to clear; the paper's Table II: scenes of 4
    levels: tuple[int, ...] = (4,)
    scenes_per_level: int | None = None
    seed: int = 0
    quality: str = "exact"
    #: ``{role: sha256}`` of the method's input files (see ``RunConfig.method_inputs``); filled
    #: in by :func:`clear_benchmark`
    method_inputs: dict = field(default_factory=dict)
    #: the :class:`~ddgc_bench.sim.execution.ExecutionConfig` fields to override; every field is
    #: filled in by :func:`clear_benchmark` (so a changed default is another configuration)
    execution: dict = field(default_factory=dict)
    #: μ of the hand–object contacts (``--friction``): in the ε that chooses the grasp and in the
    #: physics that executes it (``ExecutionConfig.mu_hand``, unless ``execution`` sets it);
    #: default the harness's, left out of the key there (folders made before it resume)
    friction: float = DEFAULT_QUALITY.mu

    def __post_init__(self) -> None:
        object.__setattr__(self, "levels", tuple(int(k) for k in self.levels))

    def check(self) -> None:
        if self.quality not in CLEAR_QUALITIES:
            from ddgc_bench.config import quality_config

            quality_config(self.quality)  # an unknown name -> did-you-mean
            raise InputError(f"--quality {self.quality}: the clearance protocol ranks grasps by ε; "
                             f"choose one of {', '.join(CLEAR_QUALITIES)}")
        from ddgc_bench.config import check_friction

        if not check_friction(self.friction) > 0:
            raise InputError(f"--friction {self.friction}: the clearance's physics needs a hand–object "
                             "friction > 0")
        if self.n_grasps < 1:
            raise InputError(f"--grasps {self.n_grasps}: must be at least 1")
        if self.n_timing < 0:
            raise InputError(f"n_timing {self.n_timing}: must be at least 0 (0: no timed request)")
        if not self.budget_factor > 0 or not math.isfinite(self.budget_factor):
            raise InputError(f"--budget-factor {self.budget_factor}: must be a positive number")
        if not self.levels or any(k < 1 for k in self.levels):
            raise InputError(f"--levels {','.join(map(str, self.levels))}: give positive object "
                             "counts, e.g. --levels 4")
        if self.scenes_per_level is not None and self.scenes_per_level < 1:
            raise InputError(f"--scenes-per-level {self.scenes_per_level}: must be at least 1")

    def key(self) -> dict:
        """The fields a resumed clearance must match (JSON-able; ``friction`` only where it is not
        the harness's)."""
        key = {**asdict(self), "levels": list(self.levels)}
        if self.friction == DEFAULT_QUALITY.mu:
            del key["friction"]
        return json.loads(json.dumps(key))


def attempt_budget(budget_factor: float, objects: int) -> int:
    """Attempts allowed in a scene of ``objects`` objects: ``budget_factor × objects`` rounded
    up (rounded to 12 digits first, so 2.0 × 4 is 8, never 9), at least 1."""
    return max(1, math.ceil(round(float(budget_factor) * int(objects), 12)))


def attempt_streams(seed: int, scene_index: int, attempt: int, objects: int) -> list[np.random.SeedSequence]:
    """The random streams of one attempt: ``objects`` method streams (object ``k`` of the scene:
    stream ``k``), then the timed request's, then the physics': a function of the run seed, the
    scene and the attempt only."""
    return np.random.SeedSequence([int(seed), int(scene_index), int(attempt)]).spawn(int(objects) + 2)


def plan_scenes(dataset, levels, scenes_per_level: int | None = None) -> list[int]:
    """Dataset indices of the available scenes with ``levels`` objects, in dataset order; with
    ``scenes_per_level`` only the first K of each level."""
    from ddgc_bench.data.manifest import scene_level

    wanted = {int(k) for k in levels}
    seen: dict[int, int] = {}
    out = []
    for i in dataset.indices:
        level = scene_level(dataset.config, i)
        if level not in wanted:
            continue
        seen[level] = seen.get(level, 0) + 1
        if scenes_per_level is None or seen[level] <= scenes_per_level:
            out.append(int(i))
    return out


def execution_config(overrides: dict):
    """The :class:`~ddgc_bench.sim.execution.ExecutionConfig` with ``overrides`` (its field
    names); an unknown name is an InputError."""
    import dataclasses

    from ddgc_bench.sim.execution import ExecutionConfig

    names = {f.name for f in dataclasses.fields(ExecutionConfig)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise InputError(f"execution settings {', '.join(unknown)}: unknown; known: {', '.join(sorted(names))}")
    base = ExecutionConfig()
    values = {}
    for k, v in overrides.items():  # JSON gives lists where the dataclass holds tuples
        values[k] = tuple(v) if isinstance(getattr(base, k), tuple) and isinstance(v, list) else v
    return replace(base, **values)


def _scene_execution_defaults(scene_config) -> dict:
    """The execution settings that follow the dataset's scenes: the table's size and thickness
    and the objects' density, so the physics holds the scene that was generated."""
    if scene_config is None:
        return {}
    return {"table_size": list(scene_config.table_size), "table_thickness": float(scene_config.table_thickness),
            "density": float(scene_config.density)}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# --------------------------------------------------------------------------- one episode (worker)

@dataclass
class _Episode:
    """The fixed inputs of one scene's episode, built once per scene."""

    config: ClearConfig
    scene: Any
    geometry: list
    object_set: Any
    scene_config: Any
    view: Any = None
    observations: dict = field(default_factory=dict)   # tuple(remaining) -> (rgb, depth, masks)

    def observation(self, remaining: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
        """``(rgb, depth, masks, source)`` of the scene with only ``remaining`` (indices into the
        scene's objects) on the table; source: ``"dataset"`` (nothing removed: the stored
        images), ``"rendered"`` or ``"rendered-flat"`` (looks not recovered)."""
        from ddgc_bench.scenes.generate import render_view, scene_view

        key = tuple(remaining)
        if key == tuple(range(len(self.scene.object_ids))):
            return self.scene.rgb, self.scene.depth, self.scene.masks, "dataset"
        if key not in self.observations:
            if self.view is None:
                self.view = scene_view(self.object_set, self.scene, self.scene_config)
            rgb, depth, masks = render_view(self.view, remaining, self.scene.world_T_object[list(remaining)])
            self.observations = {key: (rgb, depth, masks)}  # the scene only shrinks: keep one
        rgb, depth, masks = self.observations[key]
        return rgb, depth, masks, "rendered" if self.view.looks_recovered else "rendered-flat"

    def scene_input(self, remaining: list[int], target: int, images) -> Any:
        """The read-only :class:`SceneInput` of ``remaining`` with ``remaining[target]`` the target."""
        from ddgc_bench.methods.contract import SceneInput

        sc = self.scene
        arrays = {"rgb": images[0], "depth": images[1], "masks": images[2],
                  "intrinsics": sc.intrinsics, "world_T_camera": sc.world_T_camera,
                  "world_T_object": np.asarray(sc.world_T_object)[list(remaining)]}
        arrays = {k: np.array(v) for k, v in arrays.items()}
        for a in arrays.values():
            a.setflags(write=False)
        return SceneInput(object_ids=tuple(sc.object_ids[k] for k in remaining),
                          meshes=tuple(self.geometry[k].mesh for k in remaining),
                          table_height=float(sc.table.height), target=int(target),
                          scene_index=int(sc.index), object_set=sc.object_set, **arrays)


def _request(config: ClearConfig, method, inp, geometry, rng: np.random.Generator) -> dict:
    """One object's request: the method's grasps and the harness's scores, or its failure."""
    from ddgc_bench.config import quality_config
    from ddgc_bench.methods.contract import MethodError, check_output
    from ddgc_bench.runner.evaluate import score_grasps

    t0 = time.perf_counter()
    try:
        out = check_output(method.sample(inp, config.n_grasps, rng), config.n_grasps, config.method)
    except MethodError as exc:
        return {"failure": str(exc), "method_s": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - a method's bug is this request's failure, not the run's
        log.warning("method %s failed on scene %d object %s: %s", config.method, inp.scene_index,
                    inp.object_ids[inp.target], exc)
        return {"failure": f"{type(exc).__name__}: {exc}", "method_s": time.perf_counter() - t0}
    t1 = time.perf_counter()
    try:
        scores = score_grasps(inp, out, geometry, top_k=1, method=config.method,
                              quality=quality_config(config.quality, friction=config.friction))
    except Exception as exc:  # noqa: BLE001 - never the run
        log.warning("scoring failed on scene %d object %s: %s", inp.scene_index,
                    inp.object_ids[inp.target], exc)
        return {"failure": f"harness: {type(exc).__name__}: {exc}", "out": out, "method_s": t1 - t0,
                "harness_s": time.perf_counter() - t1}
    return {"out": out, "scores": scores, "method_s": t1 - t0, "harness_s": time.perf_counter() - t1}


def choose_grasp(requests: list[dict]) -> tuple[int, int] | None:
    """``(request index, grasp index)`` of the grasp to execute among the scored ``requests``
    (one per remaining object, in the scene's order): the collision-free grasp of highest ε; ties
    to the earlier request, then to the harness's rank. None when no grasp is collision-free."""
    best = None
    for j, req in enumerate(requests):
        scores = req.get("scores")
        if scores is None:
            continue
        for i in (int(i) for i in scores.rank):
            if not scores.collision_free[i]:
                continue
            eps = float(scores.epsilon[i])
            if best is None or eps > best[0]:
                best = (eps, j, i)
    return None if best is None else (best[1], best[2])


def _request_summary(remaining_index: int, obj: int, object_id: str, req: dict) -> dict:
    out = {"object": int(obj), "object_id": object_id, "index": int(remaining_index),
           "method_s": float(req["method_s"])}
    if "harness_s" in req:
        out["harness_s"] = float(req["harness_s"])
    if "scores" not in req:
        return {**out, "ok": False, "failure": req["failure"]}
    s = req["scores"]
    n = len(s.epsilon)
    free = np.asarray(s.collision_free, bool)
    return {**out, "ok": True, "n_grasps": int(n), "collision_free": int(free.sum()),
            "force_closure": int((np.asarray(s.epsilon) > 0).sum()),
            "usable": int((free & (np.asarray(s.epsilon) > 0)).sum()),
            "best_epsilon": float(np.max(np.where(free, s.epsilon, -1.0))) if n else None,
            "reasons": {str(k): int(v) for k, v in s.reasons.items()}}


def _attempt(ep: _Episode, method, remaining: list[int], attempt: int) -> dict:
    """One attempt on the scene with ``remaining`` objects (see the module notes)."""
    from ddgc_bench.methods.contract import check_output
    from ddgc_bench.sim.execution import execute_grasp

    config, scene = ep.config, ep.scene
    t_start = time.perf_counter()
    streams = attempt_streams(config.seed, scene.index, attempt, len(scene.object_ids))
    images = ep.observation(remaining)
    geometry = [ep.geometry[k] for k in remaining]
    record: dict[str, Any] = {"attempt": int(attempt), "remaining": [int(k) for k in remaining],
                              "remaining_ids": [scene.object_ids[k] for k in remaining],
                              "observation": images[3]}
    if config.n_timing and config.n_timing != config.n_grasps:
        inp = ep.scene_input(remaining, 0, images)
        t0 = time.perf_counter()
        try:
            check_output(method.sample(inp, config.n_timing, np.random.default_rng(streams[-2])),
                         config.n_timing, config.method)
            record["time_n_timing_s"] = time.perf_counter() - t0
        except Exception as exc:  # noqa: BLE001 - an untimed attempt, not a failed one
            record["time_n_timing_s"] = None
            record["timing_failure"] = f"{type(exc).__name__}: {exc}"
    requests = []
    for j, k in enumerate(remaining):
        inp = ep.scene_input(remaining, j, images)
        requests.append(_request(config, method, inp, geometry, np.random.default_rng(streams[k])))
    record["requests"] = [_request_summary(j, k, scene.object_ids[k], req)
                          for j, (k, req) in enumerate(zip(remaining, requests))]
    if config.n_timing and config.n_timing == config.n_grasps:
        first = requests[0]
        record["time_n_timing_s"] = float(first["method_s"]) if "out" in first else None
        if "out" not in first:
            record["timing_failure"] = first["failure"]
    record["method_s"] = float(sum(r["method_s"] for r in requests))
    record["harness_s"] = float(sum(r.get("harness_s", 0.0) for r in requests))
    chosen = choose_grasp(requests)
    if chosen is None:
        why = METHOD_ERROR if all("scores" not in r for r in requests) else NO_FEASIBLE_GRASP
        return {**record, "executed": False, "success": False, "failure": why, "target": None,
                "target_id": None, "disturbed": [], "disturbed_ids": [], "sim_s": 0.0,
                "attempt_s": time.perf_counter() - t_start}
    j, i = chosen
    out, scores = requests[j]["out"], requests[j]["scores"]
    world_T_hand = np.asarray(out.world_T_hand[i], np.float64)
    target = remaining[j]
    record.update({
        "executed": True, "target": int(target), "target_id": scene.object_ids[target],
        "target_index": int(j), "grasp_index": int(i),
        "grasp": {"world_T_hand": np.round(world_T_hand, 9).tolist(),
                  "method_dofs": np.round(np.asarray(out.dofs[i], np.float64), 9).tolist(),
                  "dofs": np.round(np.asarray(scores.dofs[i], np.float64), 9).tolist(),
                  "closing": str(getattr(out.closing, "value", out.closing))},
        "epsilon": float(scores.epsilon[i]), "score": float(scores.score[i]),
        "collision_free": bool(scores.collision_free[i]),
        "harness_rank": int(np.flatnonzero(np.asarray(scores.rank) == i)[0]),
    })
    t_sim = time.perf_counter()
    # the method's DOFs: the physics holds their spread and closes the fingers itself (from
    # open, or from these flexions with ExecutionConfig.approach_flexion "given")
    result = execute_grasp([g.mesh for g in geometry], np.asarray(scene.world_T_object)[remaining],
                           float(scene.table.height), int(j), world_T_hand,
                           np.asarray(out.dofs[i], np.float64), config=execution_config(config.execution),
                           seed=int(streams[-1].generate_state(1, dtype=np.uint32)[0]))
    sim_s = time.perf_counter() - t_sim
    disturbed = sorted({int(remaining[d]) for d in result.disturbed if int(d) != j})
    return {**record, "success": bool(result.success), "failure": str(result.failure),
            "disturbed": disturbed, "disturbed_ids": [scene.object_ids[d] for d in disturbed],
            "execution": _jsonable(result.to_dict()), "sim_s": sim_s,
            "attempt_s": time.perf_counter() - t_start}


def clear_scene(config: ClearConfig, dataset, scene) -> dict:
    """One scene's episode: its attempts and figures (see the module notes). A method's failure
    on one object fails that request; the physics raising ends the episode, recorded with
    ``ok`` False (its attempts so far are kept; the report leaves such scenes out of the rates)."""
    from ddgc_bench.data.build import scene_config_for
    from ddgc_bench.runner.run import _geometry, _method, _worker_cache

    k_objects = len(scene.object_ids)
    budget = attempt_budget(config.budget_factor, k_objects)
    record: dict[str, Any] = {"scene": int(scene.index), "level": int(scene.level),
                              "object_ids": list(scene.object_ids),
                              "object_real": [bool(r) for r in scene.object_real],
                              "objects": k_objects, "budget": budget}
    method = _method(config)  # outside the try: a configuration error stops the run
    objset = dataset.objects()
    ep = _Episode(config, scene, [_geometry(objset, oid) for oid in scene.object_ids], objset,
                  scene_config_for(dataset.config))
    if _worker_cache.get("warm") != _worker_cache.get("method_key"):
        # once per process, untimed: model loading and JIT compilation are not sampling time
        try:
            method.sample(ep.scene_input(list(range(k_objects)), 0, ep.observation(list(range(k_objects)))),
                          1, np.random.default_rng(0))
        except Exception as exc:  # noqa: BLE001 - the requests record the failure
            log.debug("warm-up request of %s failed: %s", config.method, exc)
        _worker_cache["warm"] = _worker_cache.get("method_key")
    remaining = list(range(k_objects))
    attempts: list[dict] = []
    error = None
    t0 = time.perf_counter()
    for a in range(budget):
        if not remaining:
            break
        try:
            rec = _attempt(ep, method, remaining, a)
        except Exception as exc:  # noqa: BLE001 - the physics failing ends this scene, not the run
            log.warning("scene %d attempt %d: %s: %s", scene.index, a, type(exc).__name__, exc)
            error = f"attempt {a}: {type(exc).__name__}: {exc}"
            break
        attempts.append(rec)
        if rec["success"]:
            remaining = [k for k in remaining if k != rec["target"]]
    removed = [a["target"] for a in attempts if a["success"]]
    successes = len(removed)
    return {**record, "ok": error is None, "error": error, "attempts": attempts,
            "n_attempts": len(attempts), "successes": successes, "removed": removed,
            "removed_ids": [scene.object_ids[k] for k in removed], "cleared": not remaining,
            "clearance": successes / k_objects if k_objects else 0.0,
            "grasp_success": successes / len(attempts) if attempts else 0.0,
            "episode_s": time.perf_counter() - t0}


def episode_observations(data: str | os.PathLike, scene_index: int, remainings) -> tuple[Any, list]:
    """The observations an episode was shown: ``(scene, [(rgb, depth, masks) per attempt])`` of
    scene ``scene_index`` of dataset ``data``, for each attempt's remaining objects (indices into
    the scene's objects), rendered as :func:`clear_scene` renders them."""
    from ddgc_bench.data.build import scene_config_for
    from ddgc_bench.data.reader import open_dataset

    with open_dataset(data) as ds:
        scene = ds.scene(int(scene_index), grasps=False)
        ep = _Episode(None, scene, [], ds.objects(), scene_config_for(ds.config))
        return scene, [ep.observation(list(r))[:3] for r in remainings]


@dataclass(frozen=True)
class ClearSceneJob:
    """One unit of work: one scene's episode. scene_record: None (the worker opens
    ``config.data``), or the scene itself without its grasp labels, with ``dataset`` its
    dataset's :class:`~ddgc_bench.runner.run.DatasetFacts` (a worker that does not share the
    client's disk), as ``run``'s shard jobs carry theirs."""

    index: int
    config: ClearConfig
    scene: int
    scene_record: Any = None
    dataset: Any = None


def run_clear_scene(job: ClearSceneJob, shared: dict | None = None) -> dict:
    """The episode of one scene (module level, so executors can pickle it). shared: the
    method's input files as bytes, for workers without the client's disk (as ``run``'s)."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.runner.run import _localised

    config = _localised(job.config, shared)
    if job.scene_record is not None:
        return clear_scene(config, job.dataset.on_worker(shared), job.scene_record)
    with open_dataset(config.data) as ds:
        scene = ds.scene(job.scene, grasps=False)
        return clear_scene(config, ds, scene)


def _shipped_jobs(config: ClearConfig, todo: list[ClearSceneJob]):
    """``todo`` with each job carrying its scene, read as the executor asks for them."""
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.runner.run import DatasetFacts

    with open_dataset(config.data) as ds:
        facts = DatasetFacts.of(ds)
        for job in todo:
            yield replace(job, scene_record=ds.scene(job.scene, grasps=False), dataset=facts)


# --------------------------------------------------------------------------- the run (parent)

def _scene_file(scene: int) -> str:
    return f"scene-{scene:06d}.json"


def _load_clear(out: Path) -> dict | None:
    return read_document(out / CLEAR_FILE, CLEAR_SCHEMA, CLEAR_SCHEMA_VERSION, "clearance")


@dataclass
class ClearSummary:
    """What a clearance run did: scenes done now and before, the output folder."""

    out: Path
    scenes_total: int
    scenes_done_before: int
    scenes_done_now: int
    seconds: float


def clear_benchmark(out: str | os.PathLike, config: ClearConfig, executor=None,
                    on_scene: Callable[[int], None] | None = None,
                    on_planned: Callable[[int, int], None] | None = None) -> ClearSummary:
    """Run (or resume) the clearance protocol into folder ``out``; see the module notes.
    ``on_planned(scenes, done before)`` once planned and checked; ``on_scene(1)`` after each
    scene written. The dataset is verified first and ``out`` locked for the call."""
    from ddgc_bench.data.verify import require_intact
    from ddgc_bench.lock import folder_lock
    from ddgc_bench.methods import load_method_class

    config.check()
    load_method_class(config.method)  # unknown method -> did-you-mean before any work
    if not Path(config.data).exists():
        raise DataError(f"{config.data}: no dataset there; make one with `ddgc-bench gen`")
    require_intact(config.data)
    with folder_lock(out, "clear"):
        return _clear_benchmark(Path(out), config, executor, on_scene, on_planned)


def _clear_benchmark(out: Path, config: ClearConfig, executor, on_scene, on_planned) -> ClearSummary:
    from ddgc_bench.data.build import scene_config_for
    from ddgc_bench.data.reader import open_dataset
    from ddgc_bench.runner.dataset_ref import dataset_record, follow_dataset
    from ddgc_bench.runner.run import _configure, execute_units, new_document

    t_start = time.perf_counter()
    with open_dataset(config.data) as ds:
        scenes = plan_scenes(ds, config.levels, config.scenes_per_level)
        scene_cfg = scene_config_for(ds.config)
        dataset_info = dataset_record(ds, config.data, levels=ds.levels())
    if not scenes:
        have = ", ".join(f"{n} of {k} object{'s' if k > 1 else ''}" for k, n in dataset_info["levels"].items() if n)
        raise DataError(f"{config.data}: no scenes of {','.join(map(str, config.levels))} objects "
                        f"(it holds {have or 'no scenes yet'}); choose --levels among those")
    config = replace(config, execution=_jsonable(asdict(execution_config(
        {**_scene_execution_defaults(scene_cfg), "mu_hand": config.friction, **config.execution}))))
    config, method_config, input_files = _configure(config)
    units = [{"index": i, "scene": s, "file": _scene_file(s), "sha256": None} for i, s in enumerate(scenes)]
    doc = _load_clear(out)
    if doc is not None:
        wanted = config.key()
        follow_dataset(out, doc, wanted, dataset_info, lambda: episode_placements(out, doc["scenes"]))
        if doc["config"] != wanted:
            raise _other_clearance(out, doc["config"], wanted)
        adopt_finished(out, units, doc["scenes"], "scene", CLEAR_FILE)
    else:
        check_writable(out)
        doc = new_document(CLEAR_SCHEMA, CLEAR_SCHEMA_VERSION, config.key(), dataset_info, method_config,
                           config.quality, config.friction)
    doc["scenes"] = units

    def write_doc() -> None:
        atomic_write_text(out / CLEAR_FILE, json.dumps(doc, indent=1, sort_keys=True))

    write_doc()
    before = sum(1 for u in units if u["sha256"])
    if on_planned:
        on_planned(len(units), before)
    todo = [ClearSceneJob(u["index"], config, u["scene"]) for u in units if not u["sha256"]]

    def commit(job: ClearSceneJob, record: dict) -> None:
        data = json.dumps({"scene": job.scene, "record": _jsonable(record)}, sort_keys=True).encode("utf-8")
        commit_unit(out / _scene_file(job.scene), data, units[job.index], write_doc, atomic_write_bytes)
        if on_scene:
            on_scene(1)

    now = execute_units(executor, run_clear_scene, todo, lambda t: _shipped_jobs(config, t), input_files,
                        config.data, commit, doc=doc)
    return ClearSummary(out, len(units), before, now, time.perf_counter() - t_start)


def _other_clearance(out: Path, there: dict, now: dict) -> InputError:
    """The error for resuming ``out`` with another configuration (a changed method input file
    included: its results are kept, not mixed with new ones)."""
    from ddgc_bench.runner.run import key_changes

    return InputError(f"{out}: holds a clearance with another configuration ({key_changes(there, now)}); "
                      "choose another --out or delete the folder")


def episode_placements(out: Path, units: list[dict], verified: bool = False) -> list[tuple[int, int, str]]:
    """``(scene, object index, object id)`` of the objects each intact finished episode of
    ``units`` (``clear.json``'s list) began with: what a resume on a moved dataset checks.
    ``verified``: the caller has checked the units' sha256."""
    from ddgc_bench.jobs.ledger import unit_problem

    found = []
    for u in units:
        if u.get("sha256") and (verified or unit_problem(out / u["file"], u["sha256"], CLEAR_FILE) is None):
            record = json.loads((out / u["file"]).read_bytes())["record"]
            first = (record.get("attempts") or [{}])[0]
            found += [(u["scene"], k, oid) for k, oid in zip(first.get("remaining", []), first.get("remaining_ids", []))]
    return found


def load_clear(out: str | os.PathLike) -> dict:
    """The ``clear.json`` of a clear folder (DataError when it is not one)."""
    doc = _load_clear(Path(out))
    if doc is None:
        raise DataError(f"{out}: no {CLEAR_FILE}; not a ddgc-bench clear folder")
    return doc


def load_episodes(out: str | os.PathLike) -> list[dict]:
    """All finished scene episodes of a clear folder, in scene order."""
    units = read_units(Path(out), load_clear(out)["scenes"], "rerun the same `ddgc-bench clear` to redo it")
    return [json.loads(data)["record"] for data in units]


def summarise_episodes(episodes: list[dict]) -> dict:
    """The plain figures of a clearance (no intervals; the report adds them): scenes, objects,
    removed, attempts, successes, clearance rate (mean over scenes), grasp success rate (over
    attempts), mean time per attempt and for ``n_timing`` grasps, failure kinds, attempts that
    disturbed a neighbour; scenes that ended in an error are counted and left out."""
    ok = [e for e in episodes if e["ok"]]
    attempts = [a for e in ok for a in e["attempts"]]
    timing = [a["time_n_timing_s"] for a in attempts if a.get("time_n_timing_s") is not None]
    kinds: dict[str, int] = {}
    for a in attempts:
        kind = a["failure"] or "success"
        kinds[kind] = kinds.get(kind, 0) + 1
    return {"scenes": len(ok), "errors": len(episodes) - len(ok),
            "objects": sum(e["objects"] for e in ok), "removed": sum(e["successes"] for e in ok),
            "attempts": len(attempts), "successes": sum(1 for a in attempts if a["success"]),
            "clearance_rate": float(np.mean([e["clearance"] for e in ok])) if ok else None,
            "grasp_success_rate": (sum(1 for a in attempts if a["success"]) / len(attempts)
                                   if attempts else None),
            "time_per_attempt_s": float(np.mean([a["attempt_s"] for a in attempts])) if attempts else None,
            "time_n_timing_s": float(np.mean(timing)) if timing else None,
            "outcomes": dict(sorted(kinds.items())),
            "disturbing_attempts": sum(1 for a in attempts if a.get("disturbed"))}
