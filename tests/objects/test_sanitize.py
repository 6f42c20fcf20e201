"""Loading and sanitising meshes; every bad input is one MeshError line naming the file."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import MeshError
from ddgc_bench.objects.sanitize import load_and_sanitize, load_mesh_file, sanitize_mesh
from ddgc_bench.objects.sources import pybullet_data_dir
from tests.objects._fixtures import box, write_obj


def test_box_is_centred_watertight_metres(tmp_path):
    path = write_obj(tmp_path / "box.obj", box(offset=(0.3, -0.2, 0.1)))
    mesh = load_and_sanitize(path)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-9)
    np.testing.assert_allclose(sorted(mesh.extents), [0.03, 0.05, 0.08], atol=1e-9)
    np.testing.assert_allclose(mesh.metadata["com_offset"], [-0.3, 0.2, -0.1], atol=1e-9)


def test_millimetre_file_detected_with_auto_units(tmp_path):
    path = write_obj(tmp_path / "mm.obj", box(extents=(80.0, 50.0, 30.0)))
    mesh = load_and_sanitize(path, units="auto")
    np.testing.assert_allclose(mesh.extents.max(), 0.08, atol=1e-9)
    np.testing.assert_allclose(load_and_sanitize(path, units="mm").extents.max(), 0.08)


def test_inverted_box_is_reoriented(tmp_path):
    m = box()
    m.invert()
    mesh = load_and_sanitize(write_obj(tmp_path / "inv.obj", m))
    assert mesh.volume > 0
    np.testing.assert_allclose(mesh.volume, 0.08 * 0.05 * 0.03, rtol=1e-9)


def test_open_box_is_repaired(tmp_path):
    m = box()
    top = np.where(m.face_normals[:, 2] > 0.9)[0]
    m.update_faces(np.setdiff1d(np.arange(len(m.faces)), top))
    assert not m.is_watertight
    mesh = load_and_sanitize(write_obj(tmp_path / "open.obj", m))
    assert mesh.is_watertight
    assert "filled holes" in mesh.metadata["sanitize"]
    np.testing.assert_allclose(mesh.volume, 0.08 * 0.05 * 0.03, rtol=1e-6)


def test_open_ring_hole_is_fan_filled():
    # a cylinder without caps: two 32-edge holes, beyond trimesh's own filler
    m = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32)
    side = np.abs(m.face_normals[:, 2]) < 0.5
    m.update_faces(np.where(side)[0])
    m.remove_unreferenced_vertices()
    mesh = sanitize_mesh(m, "tube")
    assert mesh.is_watertight and mesh.volume > 0


def test_overlapping_pieces_are_united_and_floating_piece_dropped():
    a, b = box(offset=(0, 0, 0)), box(offset=(0.04, 0, 0))
    far = box(extents=(0.01, 0.01, 0.01), offset=(0.3, 0, 0))
    mesh = sanitize_mesh(trimesh.util.concatenate([a, b, far]), "pieces")
    assert mesh.is_watertight
    assert len(mesh.split(only_watertight=False)) == 1
    np.testing.assert_allclose(mesh.extents, [0.12, 0.05, 0.03], atol=1e-6)
    assert any("dropped 1" in a for a in mesh.metadata["sanitize"])


def _assert_one_line_naming(exc: pytest.ExceptionInfo, path) -> None:
    msg = str(exc.value)
    assert str(path) in msg, msg
    assert "\n" not in msg


def test_missing_file(tmp_path):
    path = tmp_path / "nope.obj"
    with pytest.raises(MeshError, match="not found") as exc:
        load_mesh_file(path)
    _assert_one_line_naming(exc, path)


def test_text_file_named_obj(tmp_path):
    path = tmp_path / "notes.obj"
    path.write_text("these are my notes\nnot a mesh\n")
    with pytest.raises(MeshError, match="not a mesh") as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)


def test_binary_garbage_ply(tmp_path):
    path = tmp_path / "junk.ply"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MeshError) as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)


@pytest.mark.parametrize("content", ["", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"])
def test_empty_mesh(tmp_path, content):
    path = tmp_path / "empty.obj"
    path.write_text(content)
    with pytest.raises(MeshError, match="empty") as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)


def test_flat_mesh(tmp_path):
    plane = trimesh.creation.box((0.1, 0.1, 0.02))
    plane.vertices[:, 2] = 0.0
    path = write_obj(tmp_path / "flat.obj", trimesh.Trimesh(plane.vertices, plane.faces,
                                                             process=False))
    with pytest.raises(MeshError, match="degenerate") as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)
    grid = trimesh.creation.box((0.1, 0.1, 0.0001))
    grid.vertices[:, 2] = 0.0
    grid = grid.subdivide().subdivide()
    path2 = write_obj(tmp_path / "flat2.obj", grid)
    with pytest.raises(MeshError, match="flat|degenerate") as exc:
        load_and_sanitize(path2)
    _assert_one_line_naming(exc, path2)


def test_nan_vertices(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv nan 0 0.1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    with pytest.raises(MeshError, match="NaN") as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)


def test_pybullet_random_urdf_168_has_nan_vertices():
    path = pybullet_data_dir() / "random_urdfs" / "168" / "168.obj"
    with pytest.raises(MeshError, match="NaN") as exc:
        load_and_sanitize(path, scale=0.015, convex_parts=True)
    _assert_one_line_naming(exc, path)


@pytest.mark.parametrize("extents", [(5.0, 4.0, 3.0), (0.001, 0.002, 0.001)])
def test_absurd_scale(tmp_path, extents):
    path = write_obj(tmp_path / "scale.obj", box(extents=extents))
    with pytest.raises(MeshError, match="absurd scale") as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)


def test_ambiguous_auto_units(tmp_path):
    path = write_obj(tmp_path / "amb.obj", box(extents=(2.0, 1.0, 1.0)))
    with pytest.raises(MeshError, match="ambiguous") as exc:
        load_and_sanitize(path, units="auto")
    _assert_one_line_naming(exc, path)


def test_open_mesh_that_cannot_be_repaired(tmp_path):
    # a closed box with a fin: one edge shared by three faces, the fin's two edges open
    m = box()
    a, b = m.faces[0][:2]
    apex = m.vertices[[a, b]].mean(axis=0) + np.array([0.0, 0.0, 0.2])
    vertices = np.vstack([m.vertices, apex])
    faces = np.vstack([m.faces, [[a, b, len(m.vertices)]]])
    path = write_obj(tmp_path / "fin.obj", trimesh.Trimesh(vertices, faces, process=False))
    with pytest.raises(MeshError, match="not watertight") as exc:
        load_and_sanitize(path)
    _assert_one_line_naming(exc, path)


def test_bad_scale_argument(tmp_path):
    path = write_obj(tmp_path / "box.obj", box())
    with pytest.raises(MeshError, match="scale") as exc:
        load_mesh_file(path, scale=-1.0)
    _assert_one_line_naming(exc, path)


def test_unit_conversion_is_recorded_with_the_repairs(tmp_path):
    path = write_obj(tmp_path / "mm.obj", box(extents=(80.0, 50.0, 30.0)))
    actions = load_and_sanitize(path, units="auto").metadata["sanitize"]
    assert actions[0].startswith("rescaled mm → m (×0.001; largest extent 80 file units")
    assert load_and_sanitize(path, units="mm").metadata["sanitize"] == ["rescaled mm → m (×0.001)"]
    metres = write_obj(tmp_path / "m.obj", box())
    assert load_and_sanitize(metres, units="auto").metadata["sanitize"] == []


@pytest.mark.parametrize("max_faces", [100, 150, 300])
def test_decimated_box_is_still_a_closed_solid(max_faces):
    # flat sides decimate into a few degenerate faces (at 100 faces: 2, and an edge with 6
    # faces), which the clean-up after decimation removes
    dense = box().subdivide().subdivide().subdivide()  # 768 faces
    mesh = sanitize_mesh(dense, "dense box", max_faces=max_faces)
    assert len(mesh.faces) <= max_faces
    assert mesh.is_watertight and mesh.is_winding_consistent
    np.testing.assert_allclose(mesh.volume, 0.08 * 0.05 * 0.03, rtol=1e-6)
    assert any(a.startswith("decimated 768 → ") for a in mesh.metadata["sanitize"])


def test_mesh_under_max_faces_is_not_decimated():
    mesh = sanitize_mesh(trimesh.creation.icosphere(2, 0.04), "sphere", max_faces=320)
    assert len(mesh.faces) == 320 and not any("decimated" in a for a in mesh.metadata["sanitize"])


def test_touching_test_looks_only_at_faces_near_the_piece(monkeypatch):
    # Debris beside a dense solid: the distance query must not run on every face of the solid
    # (on a 2-million-face scan that built an r-tree of all faces and ran out of memory).
    big = trimesh.creation.icosphere(5, 0.05)  # 20,480 faces
    near = box((0.004, 0.004, 0.004), offset=(0.0525, 0.0, 0.0))  # 0.5 mm off the sphere
    far = box((0.004, 0.004, 0.004), offset=(0.045, 0.045, 0.045))  # in its bounding box, 2 cm off
    seen = []
    real = trimesh.proximity.closest_point

    def spy(mesh, points):
        seen.append(len(mesh.faces))
        return real(mesh, points)

    monkeypatch.setattr(trimesh.proximity, "closest_point", spy)
    mesh = sanitize_mesh(trimesh.util.concatenate([big, near, far]), "debris")
    assert any("dropped 1 separate piece" in a for a in mesh.metadata["sanitize"])
    assert len(mesh.faces) == len(big.faces) + 12  # the touching cube is kept
    assert seen and max(seen) < len(big.faces) // 20
