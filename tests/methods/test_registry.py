"""Method registry, contract validation, and the conformance check of every registered method."""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.errors import InputError
from ddgc_bench.methods import (MethodError, MethodOutput, available_methods, check_output, get_method,
                                register, unregister)
from ddgc_bench.methods.conformance import check_method


def _loadable(name):
    try:
        from ddgc_bench.methods import load_method_class

        load_method_class(name)
        return True
    except InputError:
        return False


@pytest.mark.parametrize("name", sorted(available_methods()))
def test_every_registered_method_conforms(name):
    if not _loadable(name):
        pytest.fail(f"registered method {name!r} cannot be loaded")
    assert check_method(name) == []


def test_unknown_method_suggests_closest():
    with pytest.raises(InputError, match="did you mean 'graspit'"):
        get_method("grapsit")


def test_third_party_registration_and_broken_plugin_is_reported():
    register("mine", "ddgc_bench.methods.random_approach:RandomApproach")
    try:
        assert "mine" in available_methods()
        problems = check_method("mine")
        assert problems == ["class attribute name is 'random', registered as 'mine'"]
    finally:
        unregister("mine")
    register("broken", "no_such_module_xyz:Thing")
    try:
        with pytest.raises(InputError, match="cannot be loaded"):
            get_method("broken")
    finally:
        unregister("broken")


def test_builtins_are_declared_as_entry_points_like_any_plugin():
    from importlib import metadata

    from ddgc_bench.methods import ENTRY_POINT_GROUP

    own = metadata.distribution("ddgc-bench").entry_points.select(group=ENTRY_POINT_GROUP)
    assert {ep.name for ep in own} == {"ddgc", "multifingan", "graspit", "random"}
    assert all(available_methods()[ep.name] == ep.value for ep in own)


def test_a_plugin_entry_point_is_read_and_a_builtin_name_stays_builtin(monkeypatch):
    from importlib import metadata

    from ddgc_bench.methods import ENTRY_POINT_GROUP, registry

    theirs = metadata.EntryPoints([metadata.EntryPoint("ddgc", "elsewhere:Thing", ENTRY_POINT_GROUP),
                                   metadata.EntryPoint("mine", "their_pkg.planner:Planner", ENTRY_POINT_GROUP)])
    monkeypatch.setattr(registry.metadata, "entry_points", lambda **_: theirs)
    methods = available_methods()
    assert methods["mine"] == "their_pkg.planner:Planner"
    assert methods["ddgc"] == "ddgc_model.method:DDGCMethod"


def test_missing_or_stale_metadata_is_one_line_saying_to_install(monkeypatch):
    from importlib import metadata

    from ddgc_bench.errors import DdgcBenchError
    from ddgc_bench.methods import registry

    def absent(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(registry.metadata, "distribution", absent)
    with pytest.raises(DdgcBenchError, match=r"not installed.*`pip install -e \.`"):
        available_methods()

    class Stale:
        entry_points = metadata.EntryPoints(())

    monkeypatch.setattr(registry.metadata, "distribution", lambda name: Stale())
    with pytest.raises(DdgcBenchError, match=r"declares no methods.*`pip install -e \.`"):
        get_method("random")


def test_trainability_is_read_from_the_method_class():
    from ddgc_bench.methods import model_config

    assert model_config("multifingan", train_levels=()).method == "multifingan"
    assert model_config("ddgc", "paper").encoder == "resnet50"
    with pytest.raises(InputError, match="method 'random' is not trainable.*train_config"):
        model_config("random")
    with pytest.raises(InputError, match="unknown trainable method 'ddcg' \\(did you mean 'ddgc'"):
        model_config("ddcg")


def test_bad_options_are_an_input_error():
    with pytest.raises(InputError, match="bad options"):
        get_method("random", no_such_option=1)


def _good(n):
    T = np.tile(np.eye(4), (n, 1, 1))
    return MethodOutput(T, np.zeros((n, 4)))


def test_check_output_catches_malformed_grasps():
    assert check_output(_good(3), 3, "m").world_T_hand.shape == (3, 4, 4)
    assert len(check_output(_good(2), 3, "m").dofs) == 2  # fewer than asked is allowed
    with pytest.raises(MethodError, match="shape"):
        check_output(_good(4), 3, "m")
    bad = _good(2)
    bad.world_T_hand[1, 0, 0] = np.nan
    with pytest.raises(MethodError, match="NaN"):
        check_output(bad, 2, "m")
    bad = _good(2)
    bad.world_T_hand[0, :3, :3] *= 2.0
    with pytest.raises(MethodError, match="non-rigid"):
        check_output(bad, 2, "m")
    bad = _good(2)
    bad.dofs[0, 1] = 3.0
    with pytest.raises(MethodError, match="limits"):
        check_output(bad, 2, "m")
    with pytest.raises(MethodError, match="expected MethodOutput"):
        check_output({"world_T_hand": None}, 2, "m")


def test_random_method_points_palms_at_the_target():
    from ddgc_bench.methods.conformance import tiny_scene_input

    scene = tiny_scene_input()
    out = get_method("random").sample(scene, 50, np.random.default_rng(0))
    centre = scene.world_T_object[scene.target][:3, 3]
    to_c = centre - out.world_T_hand[:, :3, 3]
    cos = np.einsum("ij,ij->i", to_c / np.linalg.norm(to_c, axis=1, keepdims=True), out.world_T_hand[:, :3, 2])
    assert (cos > 1 - 1e-9).all()
    assert (out.world_T_hand[:, 2, 3] > scene.table_height).all()
