"""Link meshes built from primitives (meshgen), their surface samples, contact candidates and fcl
geometry (surface). Closeness to GraspIt!'s own link meshes is measured against the reference data
(tests skip without it); ``python -m tests.hand.test_meshgen`` prints the figures."""

from __future__ import annotations

import math
from pathlib import Path

import fcl
import numpy as np
import pytest
import trimesh

from ddgc_bench.errors import InputError, MeshError
from ddgc_bench.hand import meshgen, surface
from ddgc_bench.hand.meshgen import LINK_NAMES

MM = 1.0e-3

#: Published vertex bounding boxes (docs/reference/barrett-bh8-280.md §8), mm, link frames.
#: Palm z min: docs/reference/barrett-bh8-280.md says -78.7, but GraspIt!'s palm geometry (meshes.json, the triangles
#: GraspIt! collides with) bottoms out at -72.75; we match the latter.
PUBLISHED_BBOX_MM = {
    "palm": ((-44.5, 44.5), (-65.1, 44.4), (-72.75, 11.7)),
    "knuckle": ((-62.3, 15.0), (-38.9, 15.0), (-12.3, 12.3)),
    "proximal": ((-82.4, 9.5), (-12.5, 13.9), (-10.5, 10.5)),
    "distal": ((-9.5, 59.0), (-9.5, 11.1), (-11.5, 11.5)),
}
GRASPIT_FILE = {"palm": "barrett_palm.obj", "knuckle": "barrett_link1.obj",
                "proximal": "barrett_link2.obj", "distal": "barrett_link3.obj"}

#: Surface distance limits (mm) asserted against GraspIt!'s meshes: what the meshes reach
#: (see _distance_stats / __main__) plus a small margin. (mean, p95) of the symmetric distance.
DISTANCE_LIMITS_MM = {
    "palm": (0.5, 2.3),  # reached 0.38 / 1.97
    "knuckle": (0.25, 0.8),  # reached 0.17 / 0.55
    "proximal": (0.25, 1.0),  # reached 0.17 / 0.72
    "distal": (0.3, 1.1),  # reached 0.20 / 0.86
}
#: Virtual contacts of GraspIt!'s BH8-280 (docs/reference/barrett-bh8-280.md §9): link → (locations mm, normal).
VIRTUAL_CONTACTS = {
    "proximal": ([(-15.86, 12.34, 0.0), (-43.14, 13.78, 0.0)], (0.0459, 0.9989, 0.0)),
    "distal": ([(20.61, 10.73, -1.36), (45.74, 9.73, -1.36)], (0.000087, 1.0, 0.0)),
    "palm": (
        [(20.0, -10.36, 0.0), (-20.0, -10.36, 0.0), (20.0, 9.64, 0.0), (-20.0, 9.64, 0.0)],
        (0.0, 0.0, 1.0),
    ),
}


@pytest.fixture(scope="module")
def built():
    return meshgen.build_link_meshes()


@pytest.fixture(scope="module")
def packaged():
    return meshgen.load_link_meshes()


# ------------------------------------------------------------------------------------ meshes


@pytest.mark.parametrize("name", LINK_NAMES)
def test_link_mesh_is_a_closed_oriented_solid(built, packaged, name):
    for mesh in (built[name], packaged[name]):
        assert mesh.is_watertight
        assert mesh.is_winding_consistent
        assert mesh.volume > 0  # outward-facing normals
        assert len(mesh.split(only_watertight=False)) == 1
        assert not np.any(mesh.area_faces < 1e-12)


@pytest.mark.parametrize("name", LINK_NAMES)
def test_vertex_counts_are_a_few_hundred(built, name):
    hi = 1000 if name == "palm" else 800
    assert 150 <= len(built[name].vertices) <= hi


@pytest.mark.parametrize("name", LINK_NAMES)
def test_bounding_box_matches_published_within_3mm(packaged, name):
    bounds_mm = packaged[name].bounds / MM  # (2, 3)
    pub = np.array(PUBLISHED_BBOX_MM[name]).T  # (2, 3)
    assert np.all(np.abs(bounds_mm - pub) <= 3.0), (bounds_mm, pub)


def test_build_is_deterministic():
    a = meshgen.build_link_meshes()
    b = meshgen.build_link_meshes()
    for name in LINK_NAMES:
        assert meshgen.mesh_to_obj_text(a[name], name) == meshgen.mesh_to_obj_text(b[name], name)


def test_packaged_obj_files_equal_a_fresh_build(built):
    for name in LINK_NAMES:
        text = (meshgen.MESH_DIR / f"{name}.obj").read_text()
        recorded = meshgen.obj_header_version(text)
        if recorded != meshgen.manifold_version():
            pytest.skip(f"packaged meshes were made with manifold3d {recorded}, installed "
                        f"{meshgen.manifold_version()}; regenerate: python -m ddgc_bench.hand.meshgen")
        assert text == meshgen.mesh_to_obj_text(built[name], name), f"{name}.obj is stale; regenerate"


@pytest.mark.parametrize("name", LINK_NAMES)
def test_packaged_geometry_equals_a_fresh_build(built, packaged, name):
    # independent of how a manifold3d version triangulates: same solid
    a, b = built[name], packaged[name]
    assert np.allclose(a.bounds, b.bounds, atol=1e-6)
    assert a.volume == pytest.approx(b.volume, rel=1e-6)
    assert a.area == pytest.approx(b.area, rel=1e-6)


def test_write_assets_and_main_write_identical_files(tmp_path):
    paths = meshgen.write_assets(tmp_path / "a")
    assert sorted(paths) == sorted(LINK_NAMES)
    assert meshgen.main(["--out", str(tmp_path / "b")]) == 0
    for name in LINK_NAMES:
        assert (tmp_path / "a" / f"{name}.obj").read_bytes() == (tmp_path / "b" / f"{name}.obj").read_bytes()
    loaded = meshgen.load_link_meshes(tmp_path / "a")
    assert all(loaded[n].is_watertight for n in LINK_NAMES)


def test_load_errors_are_one_line_and_name_the_input(tmp_path):
    with pytest.raises(InputError, match="unknown hand link mesh 'thumb'"):
        meshgen.load_link_mesh("thumb")
    with pytest.raises(MeshError, match="palm.obj"):
        meshgen.load_link_mesh("palm", tmp_path)
    (tmp_path / "palm.obj").write_text("# nothing\n")
    with pytest.raises(MeshError, match="no vertices"):
        meshgen.load_link_mesh("palm", tmp_path)


# ------------------------------------------------------------- closeness to GraspIt!'s meshes


def _outer_mask(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Samples on the outer surface of ``mesh`` (``(P,) bool``). GraspIt!'s link meshes are unions
    of overlapping parts whose internal faces are left in; a sample is internal when the ray
    leaving it along its normal first hits a face that it exits through (normal · ray > 0)."""
    tri = mesh.ray.intersects_first(points + 1e-5 * normals, normals)
    hit = tri >= 0
    internal = np.zeros(len(points), dtype=bool)
    internal[hit] = np.einsum("ij,ij->i", mesh.face_normals[tri[hit]], normals[hit]) > 0
    return ~internal


def _distance_stats(ours: trimesh.Trimesh, ref: trimesh.Trimesh, name: str, n: int = 1500) -> dict:
    """Symmetric surface distance (mm) between our link mesh and GraspIt!'s: area-uniform samples
    on each, exact closest-point distance to the other mesh; mean and 95th percentile."""
    pa, na, _ = surface.sample_mesh_surface(ours, n, seed=1)
    if name == "palm":
        # GraspIt!'s palm has no bottom cap (its 50 boundary edges): leave our bottom face out
        keep = ~((na[:, 2] < -0.99) & (pa[:, 2] < ours.bounds[0, 2] + 0.1 * MM))
        pa = pa[keep]
    pb, nb, _ = surface.sample_mesh_surface(ref, n, seed=2)
    pb = pb[_outer_mask(ref, pb, nb)]
    d_ab = trimesh.proximity.closest_point(ref, pa)[1] / MM
    d_ba = trimesh.proximity.closest_point(ours, pb)[1] / MM
    d = np.concatenate([d_ab, d_ba])
    return {
        "ours_to_ref_mean": d_ab.mean(), "ours_to_ref_p95": np.percentile(d_ab, 95),
        "ref_to_ours_mean": d_ba.mean(), "ref_to_ours_p95": np.percentile(d_ba, 95),
        "mean": d.mean(), "p95": np.percentile(d, 95), "max": d.max(),
    }


def _load_ref(ref_dir: Path, name: str) -> trimesh.Trimesh:
    return trimesh.load(ref_dir / GRASPIT_FILE[name], process=False, force="mesh")


@pytest.mark.parametrize("name", LINK_NAMES)
def test_surface_lies_close_to_graspit_mesh(graspit_ref, packaged, name):
    stats = _distance_stats(packaged[name], _load_ref(graspit_ref, name), name)
    mean_lim, p95_lim = DISTANCE_LIMITS_MM[name]
    assert stats["mean"] <= mean_lim, stats
    assert stats["p95"] <= p95_lim, stats


@pytest.mark.parametrize("name", LINK_NAMES)
def test_bounding_box_matches_graspit_mesh_within_3mm(graspit_ref, packaged, name):
    ref = _load_ref(graspit_ref, name)
    assert np.all(np.abs(packaged[name].bounds - ref.bounds) <= 3.0 * MM)


@pytest.mark.parametrize("name", sorted(VIRTUAL_CONTACTS))
def test_graspit_virtual_contacts_lie_on_our_grasping_faces(packaged, name):
    locations, normal = VIRTUAL_CONTACTS[name]
    pts = np.array(locations) * MM
    closest, dist, tri = trimesh.proximity.closest_point(packaged[name], pts)
    assert np.all(dist <= 0.5 * MM), dist / MM
    n = np.asarray(normal) / np.linalg.norm(normal)
    assert np.all(packaged[name].face_normals[tri] @ n >= math.cos(math.radians(10.0)))


# ---------------------------------------------------------------- samples and candidates


def test_surface_samples_weights_sum_to_area_and_lie_on_surface(packaged):
    samples = surface.link_surface_samples(n_per_link=1000, seed=3)
    assert sorted(samples) == sorted(LINK_NAMES)
    for name, (p, n, w) in samples.items():
        mesh = packaged[name]
        assert p.shape == (1000, 3) and n.shape == (1000, 3) and w.shape == (1000,)
        assert w.sum() == pytest.approx(mesh.area, rel=1e-9)
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
        assert trimesh.proximity.closest_point(mesh, p[:200])[1].max() < 1e-9
        # outward: a small step along the normal leaves the solid
        assert not np.any(mesh.contains(p[:200] + 1e-4 * n[:200]))


def test_surface_samples_are_deterministic_and_seeded():
    a = surface.link_surface_samples(n_per_link=500, seed=7)
    b = surface.link_surface_samples(n_per_link=500, seed=7)
    c = surface.link_surface_samples(n_per_link=500, seed=8)
    for name in LINK_NAMES:
        for x, y in zip(a[name], b[name]):
            assert np.array_equal(x, y)
        assert not np.array_equal(a[name][0], c[name][0])
    a["palm"][0][:] = 0.0  # copies: the cache is not touched
    assert np.array_equal(surface.link_surface_samples(n_per_link=500, seed=7)["palm"][0], b["palm"][0])


def test_surface_samples_by_density(packaged):
    samples = surface.link_surface_samples(density=2.0e5)  # 0.2 per mm²
    for name, (p, _, w) in samples.items():
        assert len(p) == math.ceil(packaged[name].area * 2.0e5)
        assert w.sum() == pytest.approx(packaged[name].area, rel=1e-9)
    with pytest.raises(InputError):
        surface.link_surface_samples(density=-1.0)
    with pytest.raises(InputError):
        surface.link_surface_samples(n_per_link=0)


def test_contact_candidates_lie_on_the_grasping_side():
    cands = surface.contact_candidates(n_per_link=4000, seed=0)
    assert len(cands["knuckle"][0]) == 0
    for name in ("palm", "proximal", "distal"):
        p, n, w = cands[name]
        region = surface.CONTACT_REGIONS[name]
        assert len(p) >= 100
        assert np.all(n @ np.array(region.direction) >= math.cos(region.max_angle) - 1e-12)
        assert np.all((p >= np.array(region.lo)) & (p <= np.array(region.hi)))
        assert np.all(w > 0)
    # palm: on the face at z = 0, spanning the four palm virtual contacts (±20, ±10) mm
    p = cands["palm"][0]
    assert np.allclose(p[:, 2], 0.0, atol=1.5 * MM)
    assert p[:, 0].min() < -25 * MM and p[:, 0].max() > 25 * MM
    assert p[:, 1].min() < -15 * MM and p[:, 1].max() > 15 * MM
    # proximal inner face: y ≈ 12-14 mm, normal ≈ +y; distal pad: y > 4 mm, beyond the fork
    p, n, _ = cands["proximal"]
    assert np.median(p[:, 1]) > 11 * MM and np.median(n[:, 1]) > 0.99
    p, n, _ = cands["distal"]
    assert p[:, 0].min() >= 10 * MM and p[:, 0].max() > 50 * MM and np.median(n[:, 1]) > 0.99


# --------------------------------------------------------------------------------- fcl


def _box_at(center, size=0.01):
    return fcl.CollisionObject(fcl.Box(size, size, size), fcl.Transform(np.eye(3), np.asarray(center, float)))


def _collide(a, b) -> bool:
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


@pytest.mark.parametrize("name", LINK_NAMES)
def test_fcl_geometry_collides_with_an_overlapping_box_only(packaged, name):
    assert surface.fcl_link_geometry(name) is surface.fcl_link_geometry(name)  # cached
    mesh = packaged[name]
    on_surface = mesh.vertices[np.argmax(mesh.vertices[:, 0])]  # a point on the surface
    far = mesh.bounds[1] + 0.05
    link = surface.fcl_collision_object(name)
    assert _collide(link, _box_at(on_surface))
    assert not _collide(link, _box_at(far))
    # posed: the link moved 1 m along x collides where it went, not where it was
    pose = np.eye(4)
    pose[:3, 3] = (1.0, 0.0, 0.0)
    moved = surface.fcl_collision_object(name, pose)
    assert _collide(moved, _box_at(on_surface + (1.0, 0.0, 0.0)))
    assert not _collide(moved, _box_at(on_surface))


def test_fcl_errors():
    with pytest.raises(InputError, match="unknown hand link"):
        surface.fcl_link_geometry("wrist")
    with pytest.raises(InputError, match=r"\(4, 4\)"):
        surface.fcl_collision_object("palm", np.eye(3))


if __name__ == "__main__":  # figures for the report: python -m tests.hand.test_meshgen
    from tests.conftest import graspit_reference_dir

    ref_dir = graspit_reference_dir()
    meshes = meshgen.load_link_meshes()
    print(f"{'link':9s} {'verts':>5s} {'faces':>5s} {'bbox err mm (max)':>18s} "
          f"{'mean':>6s} {'p95':>6s} {'o->r mean/p95':>14s} {'r->o mean/p95':>14s}")
    for nm in LINK_NAMES:
        m = meshes[nm]
        err = np.abs(m.bounds / MM - np.array(PUBLISHED_BBOX_MM[nm]).T).max()
        line = f"{nm:9s} {len(m.vertices):5d} {len(m.faces):5d} {err:18.2f}"
        if ref_dir is not None:
            s = _distance_stats(m, _load_ref(ref_dir, nm), nm)
            line += (
                f" {s['mean']:6.2f} {s['p95']:6.2f}"
                f" {s['ours_to_ref_mean']:6.2f}/{s['ours_to_ref_p95']:<7.2f}"
                f" {s['ref_to_ours_mean']:6.2f}/{s['ref_to_ours_p95']:<7.2f}"
            )
        print(line)
