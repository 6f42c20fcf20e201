"""The 16 GraspIt! virtual contacts: layout, posing, and agreement with GraspIt!'s link meshes."""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.geometry.se3 import make_pose, rot_y
from ddgc_bench.hand.kinematics import world_link_poses
from ddgc_bench.hand.model import BARRETT
from ddgc_bench.hand.virtual_contacts import pose_virtual_contacts, virtual_contacts


def test_layout():
    vc = virtual_contacts()
    assert len(vc.link) == 16 and vc.mu == 0.2 and vc.friction_edges == 20
    meshes = [BARRETT.links[i].mesh for i in vc.link]
    assert meshes.count("palm") == 4 and meshes.count("proximal") == 6 and meshes.count("distal") == 6
    assert vc.link.tolist() == [0, 0, 0, 0, 2, 2, 3, 3, 5, 5, 6, 6, 7, 7, 8, 8]
    assert list(zip(vc.finger.tolist(), vc.finger_link.tolist()))[::2] == [
        (-1, 0), (-1, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 0), (2, 1)
    ]
    np.testing.assert_allclose(np.linalg.norm(vc.normal, axis=1), 1.0)
    np.testing.assert_allclose(vc.location[4], [-0.01586, 0.01234, 0.0])
    np.testing.assert_allclose(vc.location[7], [0.04574, 0.00973, -0.00136])
    assert set(vc.tau_max.round(4)) == {1.6398, 1.6408, 1.6886}
    assert set(vc.r.round(4)) == {0.8538, 0.8539, 0.8604}


def test_posed_contacts(rng):
    dofs = rng.uniform(BARRETT.dof_lower, BARRETT.dof_upper, (6, 4))
    dofs[0] = 0
    W = make_pose(rot_y(rng.uniform(-1, 1, 6)), rng.normal(size=(6, 3)))
    pts, nrm = pose_virtual_contacts(W, dofs)
    assert pts.shape == (6, 16, 3) and nrm.shape == (6, 16, 3)
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0)
    vc = virtual_contacts()
    T = world_link_poses(W, dofs)
    for k in (0, 5, 11, 15):
        np.testing.assert_allclose(pts[:, k], (T[:, vc.link[k], :3, :3] @ vc.location[k]) + T[:, vc.link[k], :3, 3])
    # open hand in the palm frame: every contact faces the approach direction (+z)
    p0, n0 = pose_virtual_contacts(np.eye(4), np.zeros((1, 4)))
    assert (n0[0, :, 2] > 0.7).all()
    np.testing.assert_allclose(n0[0, :4], np.broadcast_to([0, 0, 1], (4, 3)), atol=1e-12)


def test_contacts_lie_on_graspit_link_surfaces(graspit_ref):
    trimesh = pytest.importorskip("trimesh")
    files = {"palm": "barrett_palm.obj", "proximal": "barrett_link2.obj", "distal": "barrett_link3.obj"}
    vc = virtual_contacts()
    for mesh_name, fname in files.items():
        mesh = trimesh.load(graspit_ref / fname, force="mesh", process=False)
        sel = np.array([BARRETT.links[i].mesh == mesh_name for i in vc.link])
        closest, dist, tri = trimesh.proximity.closest_point(mesh, vc.location[sel])
        assert dist.max() < 0.5e-3, mesh_name  # within half a millimetre of GraspIt!'s surface
        cos = np.sum(mesh.face_normals[tri] * vc.normal[sel], axis=1)
        assert (cos > 0.98).all(), mesh_name  # normals point outward like the surface normals
