"""Procedural templates: closed, centred, on the floor, with real-world dimensions."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from ess.errors import InputError
from ess.world.templates import (
    KINDS,
    footprint,
    load_template,
    make_template,
    template_kind,
    template_names,
)

# kind -> (longer horizontal side, shorter horizontal side, height) ranges in metres
DIMENSIONS = {
    "manipulator": ((1.2, 3.2), (0.5, 1.3), (1.2, 3.2)),
    "car_body_holder": ((4.0, 5.5), (1.5, 2.5), (1.0, 2.5)),
    "type_tag_reader": ((0.3, 1.0), (0.2, 0.6), (1.0, 2.2)),
    "lifter": ((2.5, 4.0), (2.0, 3.5), (4.0, 7.0)),
    "filtration_station": ((1.5, 3.0), (1.0, 2.5), (2.0, 4.0)),
    "conveyor": ((4.0, 14.0), (0.8, 2.0), (0.6, 1.2)),
    "closet": ((0.6, 1.4), (0.4, 0.8), (1.0, 2.2)),
    "pedestal": ((0.8, 1.5), (0.8, 1.5), (0.2, 1.0)),
    "cable_channel": ((1.0, 7.0), (0.2, 0.6), (0.03, 0.0999)),  # below the 0.1 m band
    "fence": ((0.9, 3.1), (0.03, 0.2), (1.8, 2.2)),
}


def test_every_kind_has_variants():
    names = template_names()
    assert names == sorted(names)
    for kind in KINDS:
        variants = [n for n in names if template_kind(n) == kind]
        assert len(variants) >= (8 if kind == "manipulator" else 2), kind
    assert set(template_kind(n) for n in names) == set(KINDS)


@pytest.mark.parametrize("name", template_names())
def test_template_is_closed_centred_on_floor(name):
    mesh = make_template(name)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    # Still closed when a loader merges coincident vertices (no two parts share a corner).
    assert trimesh.Trimesh(mesh.vertices, mesh.faces, process=True).is_watertight
    for part in mesh.split(only_watertight=False):
        assert part.is_watertight
    lo, hi = mesh.bounds
    assert abs((lo[0] + hi[0]) / 2) < 1e-6 and abs((lo[1] + hi[1]) / 2) < 1e-6
    assert abs(lo[2]) < 1e-9


@pytest.mark.parametrize("name", template_names())
def test_template_dimensions_are_plausible(name):
    ext = make_template(name).extents
    long_side, short_side = max(ext[:2]), min(ext[:2])
    (l0, l1), (s0, s1), (h0, h1) = DIMENSIONS[template_kind(name)]
    assert l0 <= long_side <= l1, (name, ext)
    assert s0 <= short_side <= s1, (name, ext)
    assert h0 <= ext[2] <= h1, (name, ext)


@pytest.mark.parametrize("name", ["manipulator_a", "manipulator_b"])
def test_kuka_like_arm(name):
    """The KR 210 class: ~1 m base frame, 2-2.7 m tall, the A1 axis recorded as the anchor."""
    mesh = make_template(name)
    assert 2.0 <= mesh.extents[2] <= 2.7
    foot = mesh.vertices[mesh.vertices[:, 2] < 0.1]
    assert 0.9 <= np.ptp(foot[:, 0]) <= 1.1 and 0.9 <= np.ptp(foot[:, 1]) <= 1.1
    ax, ay = mesh.metadata["ess_anchor"]
    np.testing.assert_allclose(foot[:, :2].mean(axis=0), (ax, ay), atol=1e-9)


def test_pedestal_top_is_its_height():
    for name in ("pedestal_a", "pedestal_b", "pedestal_c"):
        mesh = make_template(name)
        assert mesh.metadata["ess_top"] == pytest.approx(mesh.bounds[1][2], abs=1e-12)


def test_templates_are_deterministic_and_cached_copies():
    a = make_template("conveyor_b")
    a.apply_translation((5, 0, 0))  # must not reach the cache
    b, c = make_template("conveyor_b"), make_template("conveyor_b")
    np.testing.assert_array_equal(b.vertices, c.vertices)
    assert abs(b.bounds.mean(axis=0)[0]) < 1e-6


def test_unknown_name_lists_valid_names():
    with pytest.raises(InputError) as err:
        load_template("robot_zz", ".")
    assert "robot_zz" in str(err.value) and "manipulator_a" in str(err.value)
    assert "fence_c" in str(err.value)


@pytest.mark.parametrize("suffix", ["obj", "stl", "ply", "dae"])
def test_mesh_file_loaded_as_is(tmp_path, suffix):
    if suffix == "dae":
        pytest.importorskip("collada")
    box = trimesh.creation.box((1.0, 2.0, 0.5))
    box.apply_translation((0.25, 0.0, 0.25))  # deliberately off-centre: must stay so
    (tmp_path / "meshes").mkdir()
    box.export(tmp_path / "meshes" / f"box.{suffix}")
    mesh = load_template(f"meshes/box.{suffix}", tmp_path)
    assert isinstance(mesh, trimesh.Trimesh)
    np.testing.assert_allclose(mesh.bounds, box.bounds, atol=1e-6)


def test_missing_mesh_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_template("meshes/nothing.obj", tmp_path)


def test_footprint_of_a_turned_template():
    mesh = make_template("fence_c")  # 3.0 x 0.15 m
    turn = trimesh.transformations.rotation_matrix(np.pi / 2, (0, 0, 1))
    hull = footprint(mesh, turn)
    np.testing.assert_allclose(np.ptp(hull, axis=0), (0.15, 3.0), atol=1e-9)
