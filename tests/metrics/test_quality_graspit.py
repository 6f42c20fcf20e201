"""``hull="graspit"``: GraspIt!'s own epsilon, its qhull failures included, from its own contacts.

The golden files hold every contact GraspIt! found (point, inward normal, cof, per-contact soft
torsion) and the eps_L1 it reported. Sets that GraspIt! itself does not repeat across processes
(its ``repeat_check``: torsion or force closure changing between runs) are left out of the count.
"""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.metrics.graspit_reference import load_contact_sets
from ddgc_bench.metrics.quality import Reason, epsilon_batch

OBJECTS = ("mug", "cylinder", "box", "flask")


def _agreement(eps, ref):
    return ((eps > 0) == (ref > 0)) & ((ref <= 0) | (np.abs(eps - ref) <= 1e-6))


def test_graspit_hull_reproduces_graspit_eps_from_its_own_contacts(graspit_golden):
    agree = total = qhull_failures = 0
    for name in OBJECTS:
        g = load_contact_sets(graspit_golden / f"{name}.json")
        res = epsilon_batch(g.points, g.normals, g.com, g.max_radius, mu=g.mu, cone="soft20",
                            torsion_limits=g.torsion, hull="graspit", volume=False)
        ok = _agreement(res.epsilon, g.eps)[g.repeatable]
        agree += int(ok.sum())
        total += len(ok)
        qhull_failures += res.counts.get(str(Reason.QHULL_ERROR), 0)
        assert ok.mean() >= 0.99, name
    assert agree / total >= 0.995, f"{agree} of {total} contact sets agree"
    assert qhull_failures > 0  # GraspIt!'s options do fail on soft-contact sets, as it reports


def test_exact_hull_is_force_closure_where_graspit_qhull_failed(graspit_golden):
    """The exact hull differs from GraspIt! only where GraspIt!'s qhull stopped with an error:
    there GraspIt! says -1 while many of those sets are force closure."""
    m = load_contact_sets(graspit_golden / "mug.json")
    args = (m.points, m.normals, m.com, m.max_radius)
    g = epsilon_batch(*args, mu=m.mu, cone="soft20", torsion_limits=m.torsion, hull="graspit")
    e = epsilon_batch(*args, mu=m.mu, cone="soft20", torsion_limits=m.torsion, hull="exact")
    failed = g.reasons == Reason.QHULL_ERROR
    assert (g.epsilon[failed] == -1).all() and (g.volume[failed] == 0).all()
    assert (e.epsilon[failed] > 0).mean() > 0.5
    np.testing.assert_array_equal(e.epsilon[~failed] > 0, g.epsilon[~failed] > 0)
    both = ~failed & (g.epsilon > 0)
    # GraspIt!'s C-0.0001 merges facets within 1e-4 of each other: its epsilon is that close
    np.testing.assert_allclose(e.epsilon[both], g.epsilon[both], atol=1e-4)
    assert np.median(np.abs(e.epsilon[both] - g.epsilon[both])) < 1e-8


def test_graspit_hull_on_a_closed_set_and_a_set_outside():
    # six contacts on the faces of a cube, pushing in: force closure with friction
    normals = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    points = -0.05 * normals
    closed = epsilon_batch(points[None], normals[None], np.zeros(3), 0.0866, hull="graspit")
    exact = epsilon_batch(points[None], normals[None], np.zeros(3), 0.0866, hull="exact")
    assert closed.reasons[0] == Reason.OK
    assert closed.epsilon[0] == pytest.approx(exact.epsilon[0], abs=1e-6)
    one_side = epsilon_batch(points[None, :1], normals[None, :1], np.zeros(3), 0.0866, hull="graspit")
    assert one_side.epsilon[0] == -1 and one_side.reasons[0] != Reason.OK
    with pytest.raises(Exception, match="hull"):
        epsilon_batch(points[None], normals[None], np.zeros(3), 0.0866, hull="qhul")


def test_ragged_torsion_limits_list():
    rng = np.random.default_rng(3)
    sets = [rng.normal(size=(k, 3)) for k in (3, 5)]
    pts = [0.05 * s / np.linalg.norm(s, axis=1, keepdims=True) for s in sets]
    nrm = [-p / np.linalg.norm(p, axis=1, keepdims=True) for p in pts]
    tau = [np.full(3, 1.5e-3), np.linspace(1e-3, 2e-3, 5)]
    ragged = epsilon_batch(pts, nrm, np.zeros(3), 0.05, cone="soft20", torsion_limits=tau)
    for b in range(2):
        one = epsilon_batch(pts[b][None], nrm[b][None], np.zeros(3), 0.05, cone="soft20",
                            torsion_limits=tau[b][None])
        assert ragged.epsilon[b] == pytest.approx(one.epsilon[0], abs=1e-12)


def test_a_file_that_is_not_golden_is_one_line(tmp_path):
    from ddgc_bench.errors import DataError

    bad = tmp_path / "mug.json"
    bad.write_text('{"object": "mug"}')
    with pytest.raises(DataError, match="not a GraspIt! golden file"):
        load_contact_sets(bad)
