"""Tests of the EGAD-style procedural generator: determinism, mesh validity, sizing, descriptors."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import InputError
from ddgc_bench.objects import egad_gen

REPO_ROOT = Path(__file__).resolve().parents[2]
SEEDS = list(range(8))


def mesh_digest(mesh: trimesh.Trimesh) -> str:
    """sha256 over the vertex bytes, face bytes and the exported OBJ text."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(egad_gen.obj_text(mesh).encode())
    return h.hexdigest()


@pytest.fixture(scope="module")
def meshes() -> dict[int, trimesh.Trimesh]:
    return {s: egad_gen.generate_mesh(s) for s in SEEDS}


@pytest.fixture(scope="module")
def grid() -> dict[str, int]:
    return egad_gen.egad_eval_grid()


def test_same_seed_is_byte_identical(meshes):
    again = egad_gen.generate_mesh(3)
    first = meshes[3]
    assert again.vertices.tobytes() == first.vertices.tobytes()
    assert again.faces.tobytes() == first.faces.tobytes()
    text = egad_gen.obj_text(again)
    assert text == egad_gen.obj_text(first)
    again.vertex_normals  # noqa: B018 - fills trimesh's cache, which must not change the text
    assert egad_gen.obj_text(again) == text
    assert text.count("\nv ") == len(again.vertices) and text.count("\nf ") == len(again.faces)


def test_same_seed_is_byte_identical_in_another_process(meshes):
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "from ddgc_bench.objects import egad_gen;"
        "from tests.objects.test_egad_gen import mesh_digest;"
        "print(mesh_digest(egad_gen.generate_mesh(5)))"
    )
    env = dict(os.environ, OMP_NUM_THREADS="2", PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code, str(REPO_ROOT)], capture_output=True,
                         text=True, check=True, env=env, cwd=REPO_ROOT)
    assert out.stdout.strip() == mesh_digest(meshes[5])


def test_meshes_are_watertight_sized_and_centred(meshes):
    for seed, mesh in meshes.items():
        assert mesh.is_watertight and mesh.is_winding_consistent, seed
        assert mesh.volume > 0, seed
        assert np.max(mesh.extents) == pytest.approx(0.10, abs=1e-12), seed
        assert np.allclose(mesh.center_mass, 0.0, atol=1e-9), seed
        assert len(mesh.vertices) <= egad_gen.MAX_VERTICES
        assert len(mesh.split(only_watertight=False)) == 1


def test_resolution_and_extent_arguments():
    mesh = egad_gen.generate_mesh(2, resolution=20, max_extent=0.07)
    assert mesh.is_watertight and mesh.volume > 0
    assert np.max(mesh.extents) == pytest.approx(0.07, abs=1e-12)


def test_different_seeds_give_different_shapes(meshes):
    digests = {mesh_digest(m) for m in meshes.values()}
    assert len(digests) == len(meshes)
    volumes = np.array([m.volume for m in meshes.values()])
    assert len(np.unique(np.round(volumes, 9))) == len(meshes)


def test_gripper_rule_shrinks_only_fat_objects():
    fat = trimesh.creation.box(extents=(0.10, 0.09, 0.08))
    fitted = egad_gen.fit_to_gripper(fat, width=0.085)
    assert np.min(fitted.extents) == pytest.approx(0.8 * 0.085)
    # uniform scaling: proportions kept
    assert np.allclose(fitted.extents / fitted.extents[0], fat.extents / fat.extents[0])
    assert np.allclose(fat.extents, (0.10, 0.09, 0.08))  # input untouched

    thin = trimesh.creation.box(extents=(0.10, 0.05, 0.03))
    assert np.allclose(egad_gen.fit_to_gripper(thin, width=0.085).extents, thin.extents)


def test_gripper_rule_with_max_extent_matches_egad_script():
    box = trimesh.creation.box(extents=(0.20, 0.10, 0.05))
    out = egad_gen.fit_to_gripper(box, width=0.08, max_extent=0.08)
    assert np.allclose(out.extents, (0.08, 0.04, 0.02))
    cube = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    out = egad_gen.fit_to_gripper(cube, width=0.08, max_extent=0.08)
    assert np.allclose(out.extents, 0.064)


def test_generate_mesh_applies_gripper_rule():
    plain = egad_gen.generate_mesh(4)
    fitted = egad_gen.generate_mesh(4, gripper_width=0.05)
    limit = 0.8 * 0.05
    assert np.min(fitted.extents) <= limit + 1e-12
    if np.min(plain.extents) > limit:
        assert np.min(fitted.extents) == pytest.approx(limit)


def test_bad_arguments_raise_input_error():
    box = trimesh.creation.box()
    with pytest.raises(InputError, match="width"):
        egad_gen.fit_to_gripper(box, width=-1.0)
    with pytest.raises(InputError, match="seed"):
        egad_gen.generate_mesh(-3)
    with pytest.raises(InputError, match="resolution"):
        egad_gen.generate_mesh(0, resolution=4)
    with pytest.raises(InputError, match="max_extent"):
        egad_gen.generate_mesh(0, max_extent=float("nan"))
    with pytest.raises(InputError, match="size"):
        egad_gen.egad_eval_grid(size=0)


def test_complexity_higher_for_bumpy_shape():
    rng = np.random.default_rng(7)
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    bumpy = sphere.copy()
    bumpy.vertices = bumpy.vertices * (1.0 + 0.08 * rng.standard_normal((len(bumpy.vertices), 1)))
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    h_sphere, h_bumpy = egad_gen.shape_complexity(sphere), egad_gen.shape_complexity(bumpy)
    assert egad_gen.shape_complexity(box) == pytest.approx(0.0)  # all eight deficits are π/2
    assert h_sphere < 1.0
    assert h_bumpy > h_sphere + 1.5
    # scale-free
    assert egad_gen.shape_complexity(bumpy.copy().apply_scale(3.0)) == pytest.approx(h_bumpy)
    assert egad_gen.egad_complexity_axis(h_bumpy) == pytest.approx(np.clip(h_bumpy - 1, 0, 4) / 4)


def test_eval_grid_names_and_seeds(grid):
    expected = {f"{a}{d}" for a in "ABCDEFG" for d in range(7)}
    assert set(grid) == expected and len(grid) == 49
    assert len(set(grid.values())) == 49
    assert all(s % 2 == 0 for s in grid.values())
    assert egad_gen.egad_eval_grid() == grid  # deterministic
    assert egad_gen.egad_eval_grid(seed=1, size=2) != egad_gen.egad_eval_grid(seed=0, size=2)


def test_eval_grid_is_stratified(grid):
    rows = {a: [] for a in "ABCDEFG"}
    cols = {d: [] for d in range(7)}
    for name, seed in grid.items():
        mesh = egad_gen.generate_mesh(seed)
        rows[name[0]].append(egad_gen.shape_complexity(mesh))
        cols[int(name[1])].append(egad_gen.difficulty_proxy(mesh))
    row_means = [np.mean(rows[a]) for a in "ABCDEFG"]
    col_means = [np.mean(cols[d]) for d in range(7)]
    assert np.all(np.diff(row_means) > 0), row_means
    assert row_means[-1] > row_means[0] + 0.5
    assert np.all(np.diff(col_means) > 0), col_means


def test_train_seeds_disjoint_from_eval_grid(grid):
    train = egad_gen.egad_train_seeds(500)
    assert len(set(train)) == 500
    assert not set(train) & set(grid.values())
    assert all(s % 2 == 1 for s in train)  # eval candidates are all even
    assert egad_gen.egad_train_seeds(20) == train[:20]
    assert egad_gen.egad_train_seeds(20, seed=2) != train[:20]
    mesh = egad_gen.generate_mesh(train[0])
    assert mesh.is_watertight and mesh.volume > 0
