"""The signed-distance collision loss: sees points the sample-based loss misses, agrees with
the exact mesh distance, pushes penetrating points out."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from ddgc_model import losses as L
from ddgc_model.data import object_sdf

RES = 32


def _grid(mesh, pose=np.eye(4)):
    """obj_sdf (1, 1, R, R, R), lo / hi (1, 1, 3), pose (1, 1, 4, 4) of ``mesh`` posed by ``pose``."""
    v, lo, hi = object_sdf(mesh, None, RES)
    f = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)[None, None]  # noqa: E731
    return f(v), f(lo), f(hi), f(pose)


def _samples(mesh, pose=np.eye(4), n=256):
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=0)
    p = np.asarray(pts) @ pose[:3, :3].T + pose[:3, 3]
    q = np.asarray(mesh.face_normals[face]) @ pose[:3, :3].T
    f = lambda a: torch.as_tensor(a, dtype=torch.float32)[None, None]  # noqa: E731
    return f(p), f(q)


def _l_shape():
    """A 10 cm floor plate 1.5 cm thick with a 1.5 cm wall on one edge (non-convex)."""
    floor = trimesh.creation.box(extents=(0.10, 0.10, 0.015))
    floor.apply_translation((0.05, 0.05, 0.0075))
    wall = trimesh.creation.box(extents=(0.015, 0.10, 0.10))
    wall.apply_translation((0.0075, 0.05, 0.05))
    return trimesh.boolean.union([floor, wall], engine="manifold") if _has_manifold() else \
        trimesh.util.concatenate([floor, wall]).convex_hull


def _has_manifold() -> bool:
    try:
        import manifold3d  # noqa: F401
    except ImportError:
        return False
    return True


def test_sdf_loss_deep_inside_a_box_outside_zero_padding_zero():
    pose = np.eye(4)
    pose[:3, 3] = (0.3, -0.2, 0.05)
    sdf, lo, hi, T = _grid(trimesh.creation.box(extents=(0.1, 0.1, 0.1)), pose)
    area = torch.tensor([10.0, 10.0])
    valid = torch.tensor([[True]])
    centre = torch.tensor([[[0.3, -0.2, 0.05], [0.3, -0.2, 0.3]]])   # box centre; far above
    loss = L.sdf_collision_loss(centre, area, sdf, lo, hi, T, valid)
    # 5 cm deep: 10 mm² × 0.05² m², averaged over the one penetrating point
    assert loss.item() == pytest.approx(0.025, rel=0.1)
    outside = torch.tensor([[[0.3, -0.2, 0.11], [0.36, -0.2, 0.05]]])  # 1 cm off two faces
    assert L.sdf_collision_loss(outside, area, sdf, lo, hi, T, valid).item() == 0.0
    assert L.sdf_collision_loss(centre, area, sdf, lo, hi, T, torch.tensor([[False]])).item() == 0.0
    far = torch.tensor([[[5.0, 5.0, 5.0], [-5.0, 0.0, 0.0]]])          # outside the grid box
    assert L.sdf_collision_loss(far, area, sdf, lo, hi, T, valid).item() == 0.0


def test_sdf_loss_sees_a_point_the_sample_loss_misses_in_a_non_convex_plate():
    """In the floor plate of an L next to the wall, the nearest of 256 samples can lie on the
    wall's inner face, whose tangent plane the point is in front of: the sample-based loss
    counts it outside (0); the SDF loss gives its true depth."""
    mesh = _l_shape()
    if not mesh.is_watertight or mesh.volume < 1e-5:
        pytest.skip("no watertight L shape without manifold3d")
    pts, nrm = _samples(mesh)
    sdf, lo, hi, T = _grid(mesh)
    valid, area = torch.tensor([[True]]), torch.ones(1)
    rng = np.random.default_rng(0)
    cand = np.column_stack([rng.uniform(0.016, 0.03, 400), rng.uniform(0.01, 0.09, 400),
                            rng.uniform(0.004, 0.011, 400)])              # inside the floor plate
    inside = trimesh.proximity.signed_distance(mesh, cand) > 0.003       # trimesh: + inside
    cand = torch.as_tensor(cand[inside], dtype=torch.float32)
    missed = [p for p in cand if L.collision_loss(p[None, None], area, pts, nrm, valid).item() == 0.0]
    assert missed, "expected a floor point whose nearest sample is on the wall's inner face"
    p = missed[0][None, None]
    assert L.sdf_collision_loss(p, area, sdf, lo, hi, T, valid).item() > 1e-6


def test_sdf_loss_through_a_thin_plate_and_on_the_far_side():
    """A point just past the mid-plane of a 1 cm plate still penetrates 5 mm minus a little."""
    plate = trimesh.creation.box(extents=(0.2, 0.2, 0.01))
    sdf, lo, hi, T = _grid(plate)
    valid, area = torch.tensor([[True]]), torch.ones(1)
    p = torch.tensor([[[0.01, 0.02, -0.001]]])
    depth = L.sdf_collision_loss(p, area, sdf, lo, hi, T, valid).item() ** 0.5
    assert depth == pytest.approx(0.004, abs=0.002)
    beyond = torch.tensor([[[0.01, 0.02, -0.008]]])                      # through and out
    assert L.sdf_collision_loss(beyond, area, sdf, lo, hi, T, valid).item() == 0.0


def test_sdf_loss_gradient_is_finite_and_pushes_the_point_out():
    R = trimesh.transformations.rotation_matrix(0.7, (0.2, 1.0, 0.3))
    R[:3, 3] = (0.1, 0.0, 0.2)
    sdf, lo, hi, T = _grid(trimesh.creation.box(extents=(0.1, 0.1, 0.1)), R)
    local = np.array([0.03, 0.005, -0.01])                               # 2 cm inside the +x face
    p = torch.tensor((R[:3, :3] @ local + R[:3, 3])[None, None], dtype=torch.float32, requires_grad=True)
    loss = L.sdf_collision_loss(p, torch.ones(1), sdf, lo, hi, T, torch.tensor([[True]]))
    loss.backward()
    g = p.grad[0, 0].numpy()
    assert np.isfinite(g).all() and np.linalg.norm(g) > 0
    out = R[:3, :3] @ np.array([1.0, 0.0, 0.0])                          # the face's outward normal
    assert float(-g @ out) / np.linalg.norm(g) > 0.9


@pytest.mark.parametrize("shape", ["box", "sphere", "capsule"])
def test_grid_agrees_with_exact_mesh_distance_within_its_resolution(shape):
    mesh = {"box": lambda: trimesh.creation.box(extents=(0.08, 0.05, 0.12)),
            "sphere": lambda: trimesh.creation.icosphere(subdivisions=3, radius=0.04),
            "capsule": lambda: trimesh.creation.capsule(height=0.08, radius=0.02)}[shape]()
    pose = trimesh.transformations.rotation_matrix(1.1, (1.0, -0.4, 0.2))
    pose[:3, 3] = (-0.2, 0.1, 0.3)
    sdf, lo, hi, T = _grid(mesh, pose)
    rng = np.random.default_rng(1)
    local = rng.uniform(lo[0, 0].numpy(), hi[0, 0].numpy(), (500, 3))
    world = local @ pose[:3, :3].T + pose[:3, 3]
    got, inbox = L.sdf_query(torch.as_tensor(world[None], dtype=torch.float32), sdf, lo, hi, T)
    assert inbox.all()
    exact = -trimesh.proximity.signed_distance(mesh, local)              # trimesh: + inside
    cell = float(np.linalg.norm((hi - lo)[0, 0].numpy() / (RES - 1)))    # a cell's diagonal
    assert np.abs(got[0, 0].numpy() - exact).max() < cell
    assert np.abs(got[0, 0].numpy() - exact).mean() < 0.25 * cell


def test_scene_collision_loss_dispatches_and_configs_choose_the_form():
    from ddgc_bench.errors import InputError
    from ddgc_model.config import ModelConfig, ddgc_config
    from ddgc_model.multifingan import multifingan_config

    assert ModelConfig().collision_mode == "samples"       # old checkpoints: as trained
    assert ModelConfig.from_json('{"method": "ddgc"}').collision_mode == "samples"
    assert ddgc_config("cpu-small").collision_mode == "sdf"
    assert multifingan_config("cpu-small").collision_mode == "sdf"
    with pytest.raises(InputError):
        ModelConfig(collision_mode="parity")
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    pts, nrm = _samples(box, n=2000)
    sdf, lo, hi, T = _grid(box)
    scene = {"obj_points": pts, "obj_normals": nrm, "obj_valid": torch.tensor([[True]]),
             "obj_sdf": sdf, "obj_sdf_lo": lo, "obj_sdf_hi": hi, "obj_pose": T}
    p = torch.tensor([[[0.0, 0.0, 0.01]]])
    a = L.scene_collision_loss("samples", p, torch.ones(1), scene).item()
    b = L.scene_collision_loss("sdf", p, torch.ones(1), scene).item()
    assert a == pytest.approx(0.04**2, rel=0.2) and b == pytest.approx(0.04**2, rel=0.1)
