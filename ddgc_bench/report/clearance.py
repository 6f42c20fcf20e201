"""Clear folders (``ddgc-bench clear``) → the report's simulated Table II, the success-vs-ε
plot and a render strip of one episode.

Definitions (:mod:`ddgc_bench.runner.clearance`): *clearance rate* = objects removed / objects,
per scene, then the mean over scenes (its interval resamples scenes); *grasp success rate* =
successful attempts / attempts over all attempts (its interval resamples scenes, each weighted
by its attempts, since attempts in one scene are not independent); *time per attempt* and
*grasp sampling for 10 grasps*: means over attempts (intervals resample attempts). A scene whose
episode ended in an error is counted and left out. Success against ε: the executed attempts,
binned by the harness's ε of the executed grasp; each bin's success rate with an interval that
resamples its attempts.
"""

from __future__ import annotations

import logging
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddgc_bench.errors import InputError
from ddgc_bench.report import paper
from ddgc_bench.report.tables import ResultFolder, bootstrap_mean, cell_rng

log = logging.getLogger(__name__)

#: ε bins of the executed grasps: no force closure (ε ≤ 0), then these upper edges
EPSILON_BIN_EDGES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)
SUCCESS_VS_EPSILON_FILE = "clear_success_vs_epsilon.png"
STRIP_PREFIX = "clear-"
#: outcome columns in report order (the physics' failure kinds, then the protocol's own)
OUTCOMES = ("success", "approach_collision", "missed", "slipped", "shaken_off", "no_feasible_grasp",
            "method_error")


@dataclass
class ClearResult(ResultFolder):
    """One clear folder: its ``clear.json`` (``doc``) and finished episodes."""

    path: Path
    doc: dict
    episodes: list[dict]

    @property
    def scenes_finished(self) -> int:
        return sum(1 for u in self.doc.get("scenes", []) if u.get("sha256"))

    @property
    def scenes_total(self) -> int:
        return len(self.doc.get("scenes", []))


def split_folders(paths) -> tuple[list[Path], list[Path]]:
    """``(run folders, clear folders)`` of the report's arguments: a folder with ``run.json`` is a
    run, one with ``clear.json`` a clearance, any other folder stands for its subfolders of
    either kind; InputError naming a path that is neither."""
    from ddgc_bench.runner.clearance import CLEAR_FILE
    from ddgc_bench.runner.run import RUN_FILE

    if not paths:
        raise InputError("no results given; pass folders made by `ddgc-bench run` or `ddgc-bench clear`")
    runs: list[Path] = []
    clears: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise InputError(f"{p}: no such results folder; give folders made by `ddgc-bench run` "
                             "or `ddgc-bench clear`")
        if (p / RUN_FILE).is_file():
            runs.append(p)
        elif (p / CLEAR_FILE).is_file():
            clears.append(p)
        else:
            found_runs = sorted(q.parent for q in p.glob(f"*/{RUN_FILE}")) if p.is_dir() else []
            found_clears = sorted(q.parent for q in p.glob(f"*/{CLEAR_FILE}")) if p.is_dir() else []
            if not found_runs and not found_clears:
                raise InputError(f"{p}: no {RUN_FILE} or {CLEAR_FILE} there or in its subfolders; give "
                                 "folders made by `ddgc-bench run` or `ddgc-bench clear`")
            runs += found_runs
            clears += found_clears
    return runs, clears


def load_clearances(folders, quality: str | None = None) -> list[ClearResult]:
    """Read clear folders (each once); two clearances of one method configuration on the same
    scene of the same dataset are refused (they would count it twice). ``quality``: every
    clearance must have been made with it."""
    from ddgc_bench.runner.clearance import load_clear, load_episodes

    seen: set[Path] = set()
    out = []
    for folder in map(Path, folders):
        if folder.resolve() in seen:
            continue
        seen.add(folder.resolve())
        r = ClearResult(folder, load_clear(folder), load_episodes(folder))
        if quality is not None and r.quality != quality:
            raise InputError(f"{folder}: ranked with --quality {r.quality}, not {quality}; leave it "
                             f"out, or rerun it with `ddgc-bench clear ... --quality {quality}` into "
                             "another --out")
        out.append(r)
    owner: dict[tuple, Path] = {}
    for r in out:
        for e in r.episodes:
            key = (r.label, r.dataset_path, e["scene"])
            if key in owner:
                raise InputError(f"{owner[key]} and {r.path}: both cleared scene {e['scene']} with "
                                 f"{r.label}; give only one of them")
            owner[key] = r.path
    return out


def clear_labels(results: list[ClearResult]) -> list[str]:
    """Method labels in report order: the paper's methods first (in its order), then the others."""
    labels = sorted({r.label for r in results})
    ordered = [lab for base in paper.PAPER_METHODS for lab in labels
               if lab == base or lab.startswith(base + " (")]
    return ordered + [lab for lab in labels if lab not in ordered]


def _attempts(episodes: list[dict]) -> list[dict]:
    return [a for e in episodes for a in e["attempts"]]


def _cell(label: str, object_set: str, runs: list[ClearResult], seed: int, n_boot: int) -> dict:
    episodes = [e for r in runs for e in r.episodes if e["ok"]]
    errors = sum(1 for r in runs for e in r.episodes if not e["ok"])
    attempts = _attempts(episodes)
    key = (label, object_set, "clear")
    clearance = bootstrap_mean([e["clearance"] for e in episodes], cell_rng(seed, *key, "clearance"), n_boot)
    with_attempts = [e for e in episodes if e["attempts"]]
    success = bootstrap_mean([e["successes"] / len(e["attempts"]) for e in with_attempts],
                             cell_rng(seed, *key, "success"), n_boot,
                             weights=[len(e["attempts"]) for e in with_attempts])
    success["n_attempts"] = len(attempts)
    per_attempt = bootstrap_mean([a["attempt_s"] for a in attempts], cell_rng(seed, *key, "attempt_s"), n_boot)
    timing = bootstrap_mean([a["time_n_timing_s"] for a in attempts if a.get("time_n_timing_s") is not None],
                            cell_rng(seed, *key, "timing"), n_boot)
    outcomes: dict[str, int] = {}
    for a in attempts:
        kind = a["failure"] or "success"
        outcomes[kind] = outcomes.get(kind, 0) + 1
    executed = [a for a in attempts if a.get("executed")]
    cfg = [r.config for r in runs]
    return {"method": label, "object_set": object_set, "clears": [str(r.path) for r in runs],
            "scenes": len(episodes), "errors": errors, "objects": sum(e["objects"] for e in episodes),
            "removed": sum(e["successes"] for e in episodes), "attempts": len(attempts),
            "executed": len(executed), "successes": sum(1 for a in attempts if a["success"]),
            "scene_levels": sorted({int(e["level"]) for e in episodes}),
            "budget_factor": sorted({float(c["budget_factor"]) for c in cfg}),
            "n_grasps": sorted({int(c["n_grasps"]) for c in cfg}),
            "n_timing": sorted({int(c.get("n_timing", 10)) for c in cfg}),
            "clearance_rate": clearance, "grasp_success_rate": success,
            "time_per_attempt_s": per_attempt, "time_n_timing_s": timing,
            "outcomes": dict(sorted(outcomes.items())),
            "disturbing_attempts": sum(1 for a in executed if a.get("disturbed")),
            "per_scene_grasp_success": (float(np.mean([e["successes"] / len(e["attempts"]) for e in with_attempts]))
                                        if with_attempts else None)}


def table2(results: list[ClearResult], seed: int = 0, n_boot: int = 2000) -> list[dict]:
    """One cell per method label × object set with clearances (see the module notes)."""
    cells = []
    sets = sorted({r.object_set for r in results}, key=lambda s: (s not in paper.PAPER_SETS, s))
    for label in clear_labels(results):
        for s in sets:
            runs = [r for r in results if r.label == label and r.object_set == s]
            if runs:
                cells.append(_cell(label, s, runs, seed, n_boot))
    return cells


def epsilon_bin(eps: float) -> int:
    """The bin of ε: 0 for no force closure (ε ≤ 0), then one per :data:`EPSILON_BIN_EDGES` gap,
    the last open above."""
    if not eps > 0:
        return 0
    for i, hi in enumerate(EPSILON_BIN_EDGES[1:], start=1):
        if eps <= hi:
            return i
    return len(EPSILON_BIN_EDGES)


def epsilon_bin_labels() -> list[str]:
    e = EPSILON_BIN_EDGES
    return (["ε ≤ 0"] + [f"{e[i]:g}–{e[i + 1]:g}" for i in range(len(e) - 1)] + [f"> {e[-1]:g}"])


def success_by_epsilon(results: list[ClearResult], seed: int = 0, n_boot: int = 2000) -> list[dict]:
    """Per method label (every set pooled): the executed attempts per ε bin and their success
    rate with its interval: ``{"method", "attempts", "bins": [{"bin", "label", "attempts",
    "successes", "mean", "ci"}]}``."""
    labels = epsilon_bin_labels()
    out = []
    for label in clear_labels(results):
        executed = [a for r in results if r.label == label for e in r.episodes if e["ok"]
                    for a in e["attempts"] if a.get("executed") and a.get("epsilon") is not None]
        bins = []
        for b, name in enumerate(labels):
            hits = [float(a["success"]) for a in executed if epsilon_bin(a["epsilon"]) == b]
            st = bootstrap_mean(hits, cell_rng(seed, label, "eps-bin", b), n_boot)
            bins.append({"bin": b, "label": name, "attempts": len(hits), "successes": int(sum(hits)),
                         "mean": st["mean"], "ci": st["ci"]})
        out.append({"method": label, "attempts": len(executed), "bins": bins})
    return out


def plot_success_vs_epsilon(series: list[dict], path: Path) -> str | None:
    """Grasp success rate (95% CI as error bars) per ε bin of the executed grasp, one line per
    method; each point is labelled with its attempts. Returns the reason when nothing was drawn."""
    from ddgc_bench.report.plots import MISSING, _colour, _pyplot, _save

    plt = _pyplot()
    if plt is None:
        return MISSING
    if not any(s["attempts"] for s in series):
        return "no attempt executed a grasp"
    labels = epsilon_bin_labels()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    others: dict = {}
    for j, s in enumerate(series):
        pts = [b for b in s["bins"] if b["mean"] is not None]
        if not pts:
            continue
        x = np.array([b["bin"] for b in pts], float) + (j - (len(series) - 1) / 2) * 0.12
        y = np.array([b["mean"] for b in pts])
        ci = np.array([b["ci"] for b in pts]).reshape(-1, 2)
        ax.errorbar(x, 100 * y, yerr=100 * np.abs(ci.T - y), marker="o", capsize=3,
                    color=_colour(s["method"].split(" (")[0] if s["method"].split(" (")[0] in paper.PAPER_METHODS
                                  else s["method"], others),
                    label=f"{s['method']} ({s['attempts']} attempts)")
        for xi, yi, b in zip(x, y, pts):
            ax.annotate(f"n={b['attempts']}", (xi, 100 * yi), textcoords="offset points", xytext=(4, 4), fontsize=6)
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_xlim(-0.5, len(labels) - 0.5)
    ax.set_ylim(-5, 105)
    ax.set_xlabel("ε of the executed grasp (harness)")
    ax.set_ylabel("grasp success rate (%)")
    ax.set_title("simulated clearance: grasp success against ε", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return None


# --------------------------------------------------------------------------- render strip

def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-")


def _caption(image: np.ndarray, lines: list[str], colour) -> np.ndarray:
    """``image`` with a white caption band of ``lines`` above it, a coloured frame around it."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=11)
    h, w = image.shape[:2]
    band = 4 + 14 * len(lines)
    canvas = Image.new("RGB", (w + 6, h + band + 6), (255, 255, 255))
    canvas.paste(Image.new("RGB", (w + 6, h + 6), tuple(int(c) for c in colour)), (0, band))
    canvas.paste(Image.fromarray(image), (3, band + 3))
    draw = ImageDraw.Draw(canvas)
    for i, text in enumerate(lines):
        if draw.textlength(text, font=font) > w:  # cut to the frame's width
            while len(text) > 1 and draw.textlength(text + "..", font=font) > w:
                text = text[:-1]
            text += ".."
        draw.text((3, 2 + 14 * i), text, fill=(0, 0, 0), font=font)
    return np.asarray(canvas, np.uint8)


def _strip_frame(scene, images, attempt: dict, size: int) -> np.ndarray:
    """One attempt: the observation before it, the executed grasp drawn in (green: success,
    red: failure), scaled to ``size`` pixels high, with its caption."""
    import dataclasses

    from PIL import Image

    from ddgc_bench.scenes.preview import GRASP_COLLIDING, GRASP_FREE, GRASP_UNLABELLED, draw_grasps

    rgb, depth, masks = images
    shown = dataclasses.replace(scene, rgb=rgb, depth=depth, masks=masks)
    if attempt.get("executed"):
        g = attempt["grasp"]
        rgb = draw_grasps(shown, np.asarray(g["world_T_hand"], float)[None], np.asarray(g["dofs"], float)[None],
                          np.array([1 if attempt["success"] else 0]))
    h, w = rgb.shape[:2]
    rgb = np.asarray(Image.fromarray(rgb).resize((max(1, round(w * size / h)), size), Image.NEAREST))
    if attempt.get("executed"):  # the default font has no ε: "eps"
        result = "held" if attempt["success"] else attempt["failure"] or "failed"
        lines = [f"attempt {attempt['attempt'] + 1}: {attempt['target_id'].rsplit(':', 1)[-1]}",
                 f"eps {attempt['epsilon']:.3g}: {result}"]
        if attempt.get("disturbed"):
            lines.append(f"disturbed {len(attempt['disturbed'])}")
    else:
        lines = [f"attempt {attempt['attempt'] + 1}: nothing executed", attempt["failure"]]
    colour = GRASP_FREE if attempt["success"] else (GRASP_COLLIDING if attempt.get("executed") else GRASP_UNLABELLED)
    return _caption(rgb, lines, colour)


def render_strip(result: ClearResult, episode: dict, path: Path, size: int = 160) -> None:
    """A PNG of ``episode`` of ``result``: the observation before each attempt (re-rendered as
    the protocol rendered it) with the executed grasp drawn in, left to right."""
    from ddgc_bench.rendering import save_png
    from ddgc_bench.runner.clearance import episode_observations

    scene, images = episode_observations(result.dataset_path, episode["scene"],
                                         [a["remaining"] for a in episode["attempts"]])
    frames = [_strip_frame(scene, im, a, size) for im, a in zip(images, episode["attempts"])]
    height = max(f.shape[0] for f in frames)
    frames = [np.pad(f, ((0, height - f.shape[0]), (0, 0), (0, 0)), constant_values=255) for f in frames]
    sep = np.full((height, 4, 3), 255, np.uint8)
    parts = []
    for f in frames:
        parts += [f, sep]
    save_png(path, np.concatenate(parts[:-1], axis=1))


def pick_episode(results: list[ClearResult]) -> dict[str, tuple[ClearResult, dict]]:
    """Per method label, the episode to draw: the lowest scene index every method cleared on the
    same dataset when there is one (so the strips show the same scene), else each method's
    lowest."""
    per: dict[str, dict[tuple, tuple[ClearResult, dict]]] = {}
    for r in results:
        for e in r.episodes:
            if e["ok"] and e["attempts"]:
                per.setdefault(r.label, {})[(r.dataset_path, e["scene"])] = (r, e)
    if not per:
        return {}
    common = set.intersection(*(set(v) for v in per.values()))
    out = {}
    for label in clear_labels(results):
        if label not in per:
            continue
        keys = sorted(common) if common else sorted(per[label])
        out[label] = per[label][keys[0]]
    return out


def render_strips(results: list[ClearResult], out: Path, size: int = 160) -> dict:
    """``out/renders/clear-<method>-<set>-s<scene>.png`` per method (see :func:`pick_episode`):
    ``{"items": [{"method", "object_set", "scene", "attempts", "file"}], "skipped": [{"method", "reason"}]}``."""
    from ddgc_bench.report.renders import RENDER_DIR

    items, skipped = [], []
    picked = pick_episode(results)
    for label in clear_labels(results):
        if label not in picked:
            skipped.append({"method": label, "reason": "no finished episode with attempts"})
            continue
        r, e = picked[label]
        rel = f"{RENDER_DIR}/{STRIP_PREFIX}{_slug(label)}-{_slug(r.object_set)}-s{e['scene']:04d}.png"
        try:
            render_strip(r, e, out / rel, size)
        except Exception as exc:  # noqa: BLE001 - a missing dataset skips the strip, not the report
            log.info("render strip of %s skipped: %s", label, exc)
            skipped.append({"method": label, "reason": f"the dataset it ran on, {r.dataset_path}, cannot "
                            f"be read or rendered ({type(exc).__name__}: {exc}); put it back there to get the strip"})
            continue
        items.append({"method": label, "object_set": r.object_set, "scene": e["scene"],
                      "attempts": len(e["attempts"]), "removed": e["successes"], "objects": e["objects"],
                      "file": rel})
    return {"items": items, "skipped": skipped}


# --------------------------------------------------------------------------- provenance

def clear_command(r: ClearResult) -> str:
    """The ``ddgc-bench clear`` command that makes (or resumes) this clear folder."""
    import json

    from ddgc_bench.report.provenance import friction_argv

    c = r.config
    argv = ["ddgc-bench", "clear", "--method", c["method"], "--data", c["data"],
            "--budget-factor", f"{float(c['budget_factor']):g}", "--grasps", c["n_grasps"],
            "--levels", ",".join(str(k) for k in c["levels"]), "--seed", c["seed"]]
    if c.get("scenes_per_level"):
        argv += ["--scenes-per-level", c["scenes_per_level"]]
    if c.get("quality", "exact") != "exact":
        argv += ["--quality", c["quality"]]
    argv += friction_argv(c)
    for k, v in sorted((c.get("method_options") or {}).items()):
        argv += ["--option", f"{k}={v if isinstance(v, str) else json.dumps(v)}"]
    argv += ["--out", r.path]
    return " ".join(shlex.quote(str(a)) for a in argv)


def clear_provenance(r: ClearResult) -> dict:
    """Everything a reader needs to redo one clear folder."""
    from ddgc_bench.report.provenance import gen_command, shown_path, wall_time

    gen, gen_config = gen_command(r.dataset_path)
    c = r.config
    note = None
    if int(c.get("n_timing", 10)) != 10:
        note = (f"timed with {c['n_timing']} grasps (ClearConfig.n_timing, set through the library), "
                "so the command above does not resume this folder")
    return {"path": str(r.path), "method": r.method, "label": r.label, "object_set": r.object_set,
            "command": clear_command(r), "command_note": note, "seed": c["seed"],
            "quality": r.quality, "friction": r.friction,
            "budget_factor": c["budget_factor"], "n_grasps": c["n_grasps"], "levels": c["levels"],
            "execution": c.get("execution"), "method_config": r.doc.get("method_config"),
            "created": r.doc.get("created"), "git_commit": r.doc.get("git_commit"),
            "versions": r.doc.get("versions", {}), "scenes_finished": r.scenes_finished,
            "scenes_total": r.scenes_total, "complete": r.scenes_finished == r.scenes_total,
            "dataset": {"path": shown_path(r.dataset_path), "gen_command": gen,
                        "seed": gen_config["seed"] if gen_config else None},
            "wall": wall_time(r.doc.get("sittings"), r.scenes_finished)}
