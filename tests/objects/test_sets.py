"""Named sets (sizes, stand-ins, disjointness), TOML user sets and their errors."""

from __future__ import annotations

import numpy as np
import pytest

from ddgc_bench.errors import InputError, MeshError
from ddgc_bench.objects import get_object_set, import_objects, list_sets
from ddgc_bench.objects.sets import SET_SIZES, YCB_TRAIN
from ddgc_bench.objects.sources import (HOUSEHOLD, RANDOM_URDF_EXCLUDED, household_record,
                                        random_urdf_record)
from tests.objects._fixtures import box, write_obj


@pytest.fixture
def library(tmp_path, monkeypatch):
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))


@pytest.mark.parametrize("name,size", [("train", 138), ("egad-val", 49), ("kit", 152),
                                       ("egad-val+kit", 201)])
def test_paper_set_sizes(name, size, library):
    s = get_object_set(name)
    assert len(s) == size == SET_SIZES[name]
    assert len(set(s.ids)) == size
    summary = s.provenance_summary()
    assert summary["n"] == size and summary["real"] == 0 and summary["stand_in"] == size
    assert all(r.stands_in_for for r in s)


def test_every_listed_set_has_its_size(library):
    for name in list_sets():
        if name in ("train", "egad-val", "kit", "egad-val+kit"):
            continue
        assert len(get_object_set(name)) == SET_SIZES[name]


def test_stand_ins_are_disjoint_across_sets(library):
    train, val, kit = (get_object_set(n) for n in ("train", "egad-val", "kit"))
    ids = [set(s.ids) for s in (train, val, kit)]
    assert not ids[0] & ids[1] and not ids[0] & ids[2] and not ids[1] & ids[2]
    seeds = lambda s: {r.provenance["seed"] for r in s if r.source == "egad-gen"}  # noqa: E731
    assert len(seeds(train)) == 120 and len(seeds(val)) == 49
    assert not seeds(train) & seeds(val)
    ycb = train.records[:18]
    assert [r.stands_in_for for r in ycb] == [f"ycb:{n}" for n in YCB_TRAIN]
    assert sum(r.source == "pyb-household" for r in ycb) == len(HOUSEHOLD)
    assert {r.id.rsplit(":", 1)[1] for r in val} == {f"{c}{d}" for c in "ABCDEFG" for d in range(7)}


def test_egad_val_extents_cached_and_real_a0_replaces_stand_in(tmp_path, monkeypatch):
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))
    val = get_object_set("egad-val")
    extents = np.array([r.extents for r in val])
    np.testing.assert_allclose(extents.max(axis=1), 0.10, atol=1e-6)
    # A second listing is served from the on-disk cache: the generator never runs again.
    from ddgc_bench.objects import egad_gen

    def _no_generation(*args, **kwargs):
        raise AssertionError("egad-val listing regenerated a cached mesh")

    monkeypatch.setattr(egad_gen, "generate_mesh", _no_generation)
    monkeypatch.setattr(egad_gen, "_generate_voxel_mesh", _no_generation)
    extents2 = np.array([r.extents for r in get_object_set("egad-val")])
    np.testing.assert_array_equal(extents, extents2)
    monkeypatch.undo()
    monkeypatch.setenv("DDGC_BENCH_HOME", str(tmp_path / "home"))

    write_obj(tmp_path / "egad" / "A0.obj", box((0.05, 0.1, 0.07)))
    import_objects("egad", tmp_path / "egad")
    val = get_object_set("egad-val")
    assert len(val) == 49 and val[0].id == "egad:val:A0" and val[0].real
    assert val.get("egad:val:A0") is val[0]
    assert "egad-gen:val:A0" not in val.ids and "egad-gen:val:A1" in val.ids


def test_household_meshes_have_their_documented_sizes():
    for name, item in HOUSEHOLD.items():
        rec = household_record(name)
        assert abs(rec.extents.max() - item.size_m) < 2e-3, name
        assert rec.mesh().is_watertight, name


def test_ycb_and_kit_stand_ins_load(library):
    kit = get_object_set("kit")
    for rec in list(kit)[:20] + list(get_object_set("train"))[16:18]:
        m = rec.mesh()
        assert m.is_watertight and 0.005 < rec.extents.max() < 0.3
        np.testing.assert_allclose(m.center_mass, 0.0, atol=1e-9)
    assert all(int(r.id.split(":")[1]) not in RANDOM_URDF_EXCLUDED for r in kit)


def test_excluded_random_urdf_really_is_bad():
    with pytest.raises(MeshError, match="NaN"):
        random_urdf_record(168).mesh()


def test_unknown_set_did_you_mean():
    with pytest.raises(InputError, match="did you mean 'egad-val'"):
        get_object_set("egad-vall")


# --------------------------------------------------------------------------- TOML


def test_toml_set(tmp_path, library):
    write_obj(tmp_path / "meshes" / "cup.obj", box((80.0, 80.0, 100.0)))
    write_obj(tmp_path / "meshes" / "plate.obj", box((200.0, 200.0, 20.0)))
    spec = tmp_path / "mine.toml"
    spec.write_text('name = "mine"\nsets = ["household"]\n'
                    'objects = ["pyb-random:042", "pyb-household:duck"]\n'
                    '[[meshes]]\nglob = "meshes/*.obj"\nunits = "mm"\n')
    s = get_object_set(spec)
    assert s.name == "mine"
    assert len(s) == len(HOUSEHOLD) + 1 + 2  # duck is already in household
    cup = s.get("file:meshes/cup")
    assert cup.real and cup.source == "file"
    np.testing.assert_allclose(cup.extents, [0.08, 0.08, 0.1], atol=1e-9)
    assert get_object_set(str(spec)).ids == s.ids


@pytest.mark.parametrize("text,match", [
    ('name = "x"\nobjects = [', "invalid TOML"),
    ('nmae = "x"\n', "key 'nmae'.*did you mean 'name'"),
    ('sets = ["egad-vall"]\n', "key 'sets\\[0\\]'.*did you mean 'egad-val'"),
    ('objects = ["pyb-household:duk"]\n', "key 'objects\\[0\\]'.*did you mean"),
    ('objects = "pyb-household:duck"\n', "key 'objects'.*list of strings"),
    ('[[meshes]]\nglob = "none/*.obj"\n', "key 'meshes\\[0\\].glob'.*matches no file"),
    ('[[meshes]]\nglob = "*.obj"\nunits = "inch"\n', "key 'meshes\\[0\\].units'"),
    ('[[meshes]]\nglob = "*.obj"\nscael = 2\n', "key 'meshes\\[0\\].scael'.*did you mean 'scale'"),
    ('name = "empty"\n', "empty"),
])
def test_toml_errors_name_file_and_key(tmp_path, text, match):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        get_object_set(spec)
    assert str(spec) in str(exc.value) and "\n" not in str(exc.value)


def test_toml_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        get_object_set(tmp_path / "nope.toml")
