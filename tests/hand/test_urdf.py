"""The generated URDF: deterministic, committed, loads in PyBullet and pytorch-kinematics with
link frames equal to our FK."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest

from ddgc_bench.errors import DataError
from ddgc_bench.geometry.se3 import make_pose, matrix_to_quat_xyzw, quat_xyzw_to_matrix, rot_x, rot_z
from ddgc_bench.hand import urdf as urdf_mod
from ddgc_bench.hand.kinematics import world_link_poses
from ddgc_bench.hand.model import BARRETT, dofs_to_joints
from ddgc_bench.hand.urdf import matrix_to_rpy, revolute_joint_name, urdf_path, urdf_text, write_urdf


def test_committed_urdf_is_current_and_deterministic(tmp_path):
    text = urdf_text()
    assert text == urdf_text()
    assert urdf_path().read_text() == text, "regenerate with: python -m ddgc_bench.hand.urdf"
    out = write_urdf(tmp_path / "h.urdf")
    assert out.read_text() == text


def test_urdf_content():
    root = ET.fromstring(urdf_text())
    joints = {j.get("name"): j for j in root.findall("joint")}
    rev = [n for n, j in joints.items() if j.get("type") == "revolute"]
    assert rev == [revolute_joint_name(j.name) for j in BARRETT.joints]
    for j in BARRETT.joints:
        lim = joints[revolute_joint_name(j.name)].find("limit")
        assert float(lim.get("lower")) == j.lower and float(lim.get("upper")) == j.upper
    mimic = {n: (j.find("mimic").get("joint"), float(j.find("mimic").get("multiplier")))
             for n, j in joints.items() if j.find("mimic") is not None}
    assert mimic == {
        "c0_distal_joint": ("c0_proximal_joint", 0.333333333),
        "c1_spread_joint": ("c0_spread_joint", 1.0),
        "c1_distal_joint": ("c1_proximal_joint", 0.333333333),
        "c2_distal_joint": ("c2_proximal_joint", 0.333333333),
    }
    meshes = {}
    for link in root.findall("link"):
        m = link.find("visual/geometry/mesh")
        if m is not None:
            assert link.find("collision/geometry/mesh").get("filename") == m.get("filename")
            meshes[link.get("name")] = m.get("filename")
            mass = float(link.find("inertial/mass").get("value"))
            assert mass == next(x.mass for x in BARRETT.links if x.name == link.get("name"))
    assert meshes == {x.name: f"meshes/{x.mesh}.obj" for x in BARRETT.links}


def test_matrix_to_rpy_roundtrip(rng):
    from scipy.spatial.transform import Rotation

    mats = list(Rotation.random(20, random_state=3).as_matrix()) + [np.array(c.base)[:3, :3] for c in BARRETT.chains]
    for R in mats:
        r, pch, y = matrix_to_rpy(R)
        back = Rotation.from_euler("xyz", [r, pch, y]).as_matrix()  # extrinsic xyz = Rz·Ry·Rx
        np.testing.assert_allclose(back, R, atol=1e-12)


def test_urdf_path_missing_is_a_data_error(monkeypatch, tmp_path):
    monkeypatch.setattr(urdf_mod, "ASSETS_DIR", tmp_path)
    with pytest.raises(DataError, match="python -m ddgc_bench.hand.urdf"):
        urdf_mod.urdf_path()


def test_pybullet_link_frames_equal_fk(urdf_with_meshes, rng):
    cid = p.connect(p.DIRECT)
    try:
        world_T_hand = make_pose(rot_z([0.7]) @ rot_x([-0.4]), [0.1, -0.2, 0.3])[0]
        pos = world_T_hand[:3, 3].tolist()
        quat = matrix_to_quat_xyzw(world_T_hand[:3, :3])[0].tolist()
        body = p.loadURDF(str(urdf_with_meshes), pos, quat, useFixedBase=True, physicsClientId=cid)
        n = p.getNumJoints(body, physicsClientId=cid)
        assert n == 19  # 3 chain bases + 8 x (revolute + fixed DH)
        info = [p.getJointInfo(body, i, physicsClientId=cid) for i in range(n)]
        joint_index = {i[1].decode(): i[0] for i in info}
        link_index = {i[12].decode(): i[0] for i in info}
        revolute = [i[1].decode() for i in info if i[2] == p.JOINT_REVOLUTE]
        assert revolute == [revolute_joint_name(j.name) for j in BARRETT.joints]
        # pybullet's base pose is its inertial frame: recover the URDF palm frame
        bpos, born = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        lpos, lorn = p.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
        world_T_com = make_pose(quat_xyzw_to_matrix(born)[0], bpos)
        palm_T_com = make_pose(quat_xyzw_to_matrix(lorn)[0], lpos)
        np.testing.assert_allclose(world_T_com @ np.linalg.inv(palm_T_com), world_T_hand, atol=1e-9)

        dofs = np.vstack([np.zeros(4), rng.uniform(BARRETT.dof_lower, BARRETT.dof_upper, (4, 4))])
        for d in dofs:
            q = dofs_to_joints(d[None])[0]
            for j, val in zip(BARRETT.joints, q):
                p.resetJointState(body, joint_index[revolute_joint_name(j.name)], val, physicsClientId=cid)
            ours = world_link_poses(world_T_hand, d[None])[0]
            for li, link in enumerate(BARRETT.links):
                if li == BARRETT.palm_link:
                    continue
                st = p.getLinkState(body, link_index[link.name], computeForwardKinematics=True, physicsClientId=cid)
                T = make_pose(quat_xyzw_to_matrix(st[5])[0], st[4])
                np.testing.assert_allclose(T, ours[li], atol=1e-6, err_msg=link.name)
    finally:
        p.disconnect(cid)


def test_pytorch_kinematics_loads_urdf_file():
    import pytorch_kinematics as pk
    import torch

    chain = pk.build_chain_from_urdf(urdf_path().read_text()).to(dtype=torch.float64)
    assert chain.get_joint_parameter_names() == [revolute_joint_name(j.name) for j in BARRETT.joints]
    assert set(BARRETT.link_names) <= set(chain.get_link_names())
    lo, hi = chain.get_joint_limits()
    np.testing.assert_allclose(lo, BARRETT.joint_lower)
    np.testing.assert_allclose(hi, BARRETT.joint_upper)
