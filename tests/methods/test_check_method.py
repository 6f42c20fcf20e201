"""``ddgc-bench check-method``: the conformance check check by check; the example plug-in passes
it (by path, and installed through its entry point); broken plug-ins fail it naming the check;
the output check reads the hand's DOFs and limits from the hand model (a second, synthetic hand)."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ddgc_bench.methods import MethodError, MethodOutput, check_output
from ddgc_bench.methods.conformance import CHECKS, run_checks
from ddgc_bench.methods.random_approach import RandomApproach
from tests.cli._util import WAIT_S, run
from tests.conftest import REPO_ROOT

EXAMPLE = REPO_ROOT / "examples" / "ddgc-bench-example-plugin"
EXAMPLE_CLASS = "ddgc_example_plugin.planner:TopDownPlanner"


@pytest.fixture
def example_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    yield
    for name in [m for m in sys.modules if m.startswith("ddgc_example_plugin")]:
        del sys.modules[name]


# --------------------------------------------------------------------------- broken plug-ins

class WrongShapes(RandomApproach):
    name = "wrong-shapes"

    def sample(self, scene, n, rng):
        out = super().sample(scene, n, rng)
        return MethodOutput(out.world_T_hand, out.dofs[:, :3])  # 3 DOFs for a 4-DOF hand


class IgnoresRng(RandomApproach):
    name = "ignores-rng"

    def sample(self, scene, n, rng):
        return super().sample(scene, n, np.random.default_rng(0))  # its own fixed seed


class GlobalRandom(RandomApproach):
    name = "global-random"

    def sample(self, scene, n, rng):
        return super().sample(scene, n, np.random.default_rng())  # fresh entropy every call


class PastTheLimits(RandomApproach):
    name = "past-the-limits"

    def sample(self, scene, n, rng):
        out = super().sample(scene, n, rng)
        out.dofs[:, 1] = 3.0  # flexion beyond 140°
        return out


class WritesIntoTheScene(RandomApproach):
    name = "writes-into-the-scene"

    def sample(self, scene, n, rng):
        scene.depth[0, 0] = 0.0
        return super().sample(scene, n, rng)


class MovesAMesh(RandomApproach):
    name = "moves-a-mesh"

    def sample(self, scene, n, rng):
        scene.meshes[1 - scene.target].apply_translation([0.01, 0.0, 0.0])  # a neighbour's mesh
        return super().sample(scene, n, rng)


class Stateful(RandomApproach):
    name = "stateful"

    def __init__(self, **kw):
        super().__init__(**kw)
        self.calls = 0

    def sample(self, scene, n, rng):
        self.calls += 1
        out = super().sample(scene, n, rng)
        if self.calls > 6:  # after the checks' first calls: results drift with the call count
            out.world_T_hand[:, :3, 3] += 0.001 * self.calls
        return out


def _failed(target):
    return {c.name: c for c in run_checks(target) if not c.ok}


def test_every_check_is_reported_and_the_builtin_passes():
    results = run_checks("random")
    assert [c.name for c in results] == list(CHECKS) and all(c.ok for c in results)
    assert "timed by the harness" in results[-1].detail


@pytest.mark.parametrize("cls,check,needle", [
    (WrongShapes, "output", r"dofs has shape (1, 3), expected (1, 4)"),
    (IgnoresRng, "rng", "ignores the rng argument"),
    (GlobalRandom, "determinism", "differs between two calls with the same seed"),
    (PastTheLimits, "limits", "outside the BH8-280 limits"),
    (WritesIntoTheScene, "inputs", "tried to write into the scene"),
    (MovesAMesh, "inputs", "changed the scene's meshes or arrays"),
    (Stateful, "timing", "must not depend on earlier calls"),
])
def test_a_broken_plugin_fails_the_check_it_breaks(cls, check, needle, capsys):
    failed = _failed(f"{__name__}:{cls.__name__}")
    assert check in failed and needle in failed[check].detail, failed
    assert {n for n, c in failed.items() if c.problems} == {check}, failed  # that check alone
    if cls in (WrongShapes, WritesIntoTheScene):  # nothing well-formed: the checks on grasps cannot run
        assert set(failed) == {check, "limits", "determinism", "rng", "timing"}
        assert failed["rng"].detail.startswith("not checked")
    code, stdout, err = run(["check-method", f"{__name__}:{cls.__name__}"], capsys)
    assert code == 1 and f"FAIL {check}" in stdout
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "fails the conformance check" in lines[0] and check in lines[0], err


def test_the_example_plugin_passes_by_its_class_path(example_on_path, capsys):
    assert all(c.ok for c in run_checks(EXAMPLE_CLASS))
    code, stdout, err = run(["check-method", EXAMPLE_CLASS], capsys)
    assert code == 0, err
    assert stdout.count("PASS") == len(CHECKS) and "passes all 7 checks" in stdout


def test_the_example_plugin_installed_is_found_through_its_entry_point(tmp_path):
    """pip install (no dependencies, no build isolation: setuptools is here) into a folder that
    the CLI process then has on its path: the entry point, not a path, names the method."""
    src = tmp_path / "src"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("build", "*.egg-info"))  # pip builds in place
    target = tmp_path / "site"
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                          "--no-index", "--quiet", "--target", str(target), str(src)],
                         capture_output=True, text=True, timeout=WAIT_S)
    if pip.returncode != 0:
        pytest.skip(f"pip could not install the example here: {pip.stderr.strip().splitlines()[-1:]}")
    assert list(target.glob("ddgc_bench_example_plugin-*.dist-info/entry_points.txt"))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO_ROOT), str(target)])}
    code = "import sys; from ddgc_bench.cli.main import main; sys.argv[0] = 'ddgc-bench'; main()"
    r = subprocess.run([sys.executable, "-c", code, "check-method", "example-topdown"], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=WAIT_S)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("PASS") == len(CHECKS) and "method 'example-topdown' passes" in r.stdout


# --------------------------------------------------------------------------- hands as data

def synthetic_hand():
    """A 3-DOF hand with other limits than the BH8-280's (spread 0..1 rad, flexions 0..0.5 rad)."""
    from ddgc_bench.hand.model import BARRETT, Dof

    dofs = (Dof("spread", 0.0, 1.0, 0.0, "rigid"), Dof("a", 0.0, 0.5, 1.0, "breakaway"),
            Dof("b", 0.0, 0.5, 1.0, "breakaway"))
    return dataclasses.replace(BARRETT, name="Synthetic3", label="synthetic hand", dofs=dofs)


def test_the_output_check_enforces_the_hand_models_limits():
    from ddgc_bench.methods.contract import limit_dofs

    hand = synthetic_hand()
    T = np.tile(np.eye(4), (2, 1, 1))
    ok = np.array([[0.9, 0.4, 0.0], [0.0, 0.5 + 5e-6, 0.5]])  # a float32 step past a limit: clamped
    assert check_output(MethodOutput(T, ok), 2, "m", hand=hand).dofs[1, 1] == 0.5
    with pytest.raises(MethodError, match=r"grasp 0 has a = 0.6 rad, outside the synthetic hand limits \[0, 0.5\]"):
        check_output(MethodOutput(T, np.array([[0.1, 0.6, 0.0], [0.0, 0.0, 0.0]])), 2, "m", hand=hand)
    with pytest.raises(MethodError, match=r"spread = 1.5 rad, outside the synthetic hand limits"):
        check_output(MethodOutput(T, np.array([[1.5, 0.0, 0.0]] * 2)), 2, "m", hand=hand)  # fine on a BH8-280
    with pytest.raises(MethodError, match=r"dofs has shape \(2, 4\), expected \(2, 3\) \(spread, a, b of the synthetic"):
        check_output(MethodOutput(T, np.zeros((2, 4))), 2, "m", hand=hand)
    bh = np.array([[1.5, 2.0, 2.0, 2.0]] * 2)  # within the BH8-280's limits, not within the synthetic's
    assert check_output(MethodOutput(T, bh), 2, "m").dofs.shape == (2, 4)
    np.testing.assert_array_equal(limit_dofs(np.array([[1.0, 0.5, 0.0]]), "m", hand=hand), [[1.0, 0.5, 0.0]])
    failed = {c.name for c in run_checks("random", hand=hand) if not c.ok}
    assert "output" in failed  # a BH8-280 method's 4 DOFs are not this hand's 3
