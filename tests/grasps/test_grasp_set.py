"""GraspSet: construction, validation, select/concat, dict round trip."""

import numpy as np
import pytest

from ddgc_bench.errors import DataError, InputError
from ddgc_bench.grasps.grasp_set import GraspSet
from ddgc_bench.hand import dofs_to_joints


def _set(n=5, frame="object"):
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, 0, 3] = np.arange(n)
    dofs = np.column_stack([np.linspace(0, 1, n), np.full((n, 3), 0.5)])
    return GraspSet.create(poses, dofs, epsilon=np.r_[np.full(n - 2, -1.0), 0.1, 0.3], volume=np.ones(n),
                           standoff=np.full(n, 0.02), roll=np.zeros(n), frame=frame,
                           extra={"n_contacts": np.arange(n)}, meta={"object_id": "x"})


def test_defaults_and_derived_joints():
    g = _set()
    np.testing.assert_allclose(g.joints, dofs_to_joints(g.dofs))
    np.testing.assert_allclose(g.spread, g.dofs[:, 0])
    np.testing.assert_allclose(g.approach, np.tile([0, 0, 1.0], (5, 1)))
    assert g.collision_free.all() and len(g) == 5


def test_select_concat_roundtrip(tmp_path):
    g = _set()
    s = g.select(g.epsilon > 0)
    assert len(s) == 2 and s.extra["n_contacts"].tolist() == [3, 4]
    c = GraspSet.concat([g, s])
    assert len(c) == 7 and c.extra["n_contacts"].tolist() == [0, 1, 2, 3, 4, 3, 4]
    np.savez(tmp_path / "g.npz", **c.to_dict())
    with np.load(tmp_path / "g.npz") as d:
        back = GraspSet.from_dict({k: d[k] for k in d.files})
    for k in ("poses", "dofs", "joints", "epsilon", "volume", "collision_free", "standoff"):
        np.testing.assert_array_equal(getattr(back, k), getattr(c, k))
    assert back.meta == {"object_id": "x"} and back.frame == "object"
    with pytest.raises(InputError, match="frame"):
        GraspSet.concat([g, _set(frame="world")])


def test_bad_input():
    poses = np.tile(np.eye(4), (2, 1, 1))
    dofs = np.zeros((2, 4))
    bad = poses.copy()
    bad[1, 2, 3] = np.nan
    with pytest.raises(InputError, match="poses"):
        GraspSet.create(bad, dofs)
    shear = poses.copy()
    shear[0, 0, 1] = 0.3
    with pytest.raises(InputError, match="poses"):
        GraspSet.create(shear, dofs)
    with pytest.raises(InputError, match="dofs"):
        GraspSet.create(poses, np.full((2, 4), 9.0))
    with pytest.raises(InputError, match="frame"):
        GraspSet.create(poses, dofs, frame="camera")
    d = _set().to_dict()
    d["schema"] = np.array(99)
    with pytest.raises(DataError, match="schema"):
        GraspSet.from_dict(d)
