"""Prior models of the PK phase (§3.3.1): map_server YAML images, octrees, world folders, floor."""

from __future__ import annotations

import numpy as np
import pytest
from ess.errors import InputError
from ess.maps import OccupancyMap
from ess.planning.grid2d import FREE, OCCUPIED, UNKNOWN
from ess.planning.prior import detect_floor, load_prior
from PIL import Image

W, H, RES, ORIGIN = 40, 30, 0.05, (-1.0, 2.0)
FREE_PX, OCC_PX, UNKNOWN_PX = 254, 0, 205  # what map_saver writes


def drawn_image() -> tuple[np.ndarray, np.ndarray]:
    """A 40x30 image (row 0 = top) with a wall, an unknown block, a corner pixel, and the
    cell values map_server must give each pixel."""
    img = np.full((H, W), FREE_PX, np.uint8)
    img[5:26, 20] = OCC_PX  # a vertical wall
    img[25, 10:30] = OCC_PX  # and a horizontal one near the bottom
    img[0:4, 30:40] = UNKNOWN_PX  # unknown block at the top right
    img[0, 0] = OCC_PX  # the corner pixel that pins origin and flip
    want = np.full((H, W), FREE, np.uint8)
    want[img == OCC_PX] = OCCUPIED
    want[img == UNKNOWN_PX] = UNKNOWN
    return img, want


def write_map(folder, img, name="map.pgm", **meta) -> object:
    Image.fromarray(img).save(folder / name)
    fields = {"image": name, "resolution": RES, "origin": [*ORIGIN, 0.0], "negate": 0,
              "occupied_thresh": 0.65, "free_thresh": 0.196, **meta}
    path = folder / "map.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in fields.items() if v is not None))
    return path


@pytest.mark.parametrize("name", ["map.pgm", "map.png"])
def test_map_server_round_trip(tmp_path, name):
    img, want = drawn_image()
    prior = load_prior(write_map(tmp_path, img, name))
    assert prior.kind == "2d" and prior.occupancy is None and prior.floor_z == 0.0
    assert prior.resolution == RES and prior.grid.origin == pytest.approx(ORIGIN)
    # data[y, x] with y up: image row r is grid row H-1-r.
    np.testing.assert_array_equal(prior.grid.data, want[::-1])
    corner = np.array([[ORIGIN[0] + 0.5 * RES, ORIGIN[1] + (H - 0.5) * RES]])
    cell = prior.grid.world_to_cell(corner)[0]
    assert tuple(cell) == (0, H - 1)
    assert prior.grid.data[cell[1], cell[0]] == OCCUPIED
    assert prior.grid.cell_to_world([[0, H - 1]])[0] == pytest.approx(corner[0])


def test_negate_and_colour_image(tmp_path):
    img, want = drawn_image()
    rgb = np.repeat((255 - img)[..., None], 3, axis=2)  # negate: dark = free
    prior = load_prior(write_map(tmp_path, rgb, "map.png", negate=1))
    np.testing.assert_array_equal(prior.grid.data, want[::-1])


@pytest.mark.parametrize("field", ["image", "resolution", "origin"])
def test_yaml_missing_key(tmp_path, field):
    path = write_map(tmp_path, drawn_image()[0], **{field: None})
    with pytest.raises(InputError, match=rf"map.yaml: field '{field}': missing key"):
        load_prior(path)


@pytest.mark.parametrize("meta, message", [
    ({"resolution": 0}, "resolution must be > 0"),
    ({"resolution": -0.1}, "resolution must be > 0"),
    ({"origin": [0.0, 0.0, 0.3]}, "rotated maps are not supported"),
    ({"image": "absent.pgm"}, "field 'image': cannot read the map image"),
    ({"mode": "fancy"}, "field 'mode'"),
    ({"free_thresh": 0.9}, "free_thresh <= occupied_thresh"),
    ({"occupied_thresh": "high"}, "thresholds must be numbers"),
])
def test_yaml_bad_values(tmp_path, meta, message):
    with pytest.raises(InputError, match=message):
        load_prior(write_map(tmp_path, drawn_image()[0], **meta))


def test_unreadable_image_missing_path_unknown_extension(tmp_path):
    path = write_map(tmp_path, drawn_image()[0])
    (tmp_path / "map.pgm").write_bytes(b"not an image")
    with pytest.raises(InputError, match="cannot read the map image"):
        load_prior(path)
    with pytest.raises(InputError, match="no such prior model"):
        load_prior(tmp_path / "nothing.bt")
    (tmp_path / "map.txt").write_text("x")
    with pytest.raises(InputError, match=r"map.txt: unknown prior type '.txt'"):
        load_prior(tmp_path / "map.txt")
    with pytest.raises(InputError, match="must hold model.bt"):
        load_prior(tmp_path)


def test_octree_without_occupied_voxels(tmp_path):
    tree = OccupancyMap(0.1)
    tree.set_free(np.array([[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]]))
    tree.write(tmp_path / "empty.bt")
    with pytest.raises(InputError, match=r"empty.bt: the map has no occupied voxels"):
        load_prior(tmp_path / "empty.bt")


def synthetic_room(floor: float) -> OccupancyMap:
    """4 x 3 m room at 0.1 m: a floor layer [floor, floor + 0.1), walls 2 m high, a plate
    within the floor's layer (driven over) and a box 0.3-0.6 m above the floor."""
    res = 0.1
    tree = OccupancyMap(res)
    xs, ys = np.meshgrid(np.arange(40) + 0.5, np.arange(30) + 0.5, indexing="ij")
    xy = np.stack([xs.ravel(), ys.ravel()], axis=1) * res
    tree.set_occupied(np.c_[xy, np.full(len(xy), floor + 0.05)])
    wall = (xy[:, 0] < 0.1) | (xy[:, 0] > 3.9) | (xy[:, 1] < 0.1) | (xy[:, 1] > 2.9)
    for z in np.arange(1, 20) * res + floor + 0.05:
        tree.set_occupied(np.c_[xy[wall], np.full(wall.sum(), z)])
    box = (np.abs(xy[:, 0] - 2.0) < 0.3) & (np.abs(xy[:, 1] - 1.5) < 0.3)
    for z in (0.35, 0.45, 0.55):
        tree.set_occupied(np.c_[xy[box], np.full(box.sum(), floor + z)])
    plate = (np.abs(xy[:, 0] - 1.0) < 0.2) & (np.abs(xy[:, 1] - 1.0) < 0.2)
    tree.set_occupied(np.c_[xy[plate], np.full(plate.sum(), floor + 0.05)])
    return tree


@pytest.mark.parametrize("floor", [0.0, 0.3, -0.5])
def test_floor_and_projection_of_a_synthetic_room(tmp_path, floor):
    tree = synthetic_room(floor)
    assert detect_floor(tree) == pytest.approx(floor, abs=1e-9)
    tree.write(tmp_path / "room.bt")
    prior = load_prior(tmp_path / "room.bt", start=(1, 2))
    assert prior.kind == "3d" and prior.floor_z == pytest.approx(floor)
    assert prior.start_xy == (1.0, 2.0) and prior.resolution == pytest.approx(0.1)
    g = prior.grid

    def at(x, y):
        c = g.world_to_cell(np.array([[x, y]]))[0]
        return g.data[c[1], c[0]]

    assert at(2.0, 1.5) == OCCUPIED and at(0.05, 1.5) == OCCUPIED  # box, wall
    assert at(1.0, 1.0) == FREE and at(3.0, 1.0) == FREE  # plate driven over, open floor
    # A floor given by hand moves the band: 0.5 m higher, the box's top layer still counts.
    high = load_prior(tmp_path / "room.bt", floor_z=floor + 0.5)
    assert high.floor_z == floor + 0.5
    c = high.grid.world_to_cell(np.array([[2.0, 1.5]]))[0]
    assert high.grid.data[c[1], c[0]] == FREE


def test_floor_of_geb079(real_map):
    # By hand: occupied voxels per 0.08 m layer (centre z: count) are -0.28: 1, -0.20: 2648,
    # -0.12: 17895, -0.04: 18592, 0.04: 3591, 0.12: 3265. The floor points fill the two layers
    # [-0.16, -0.08) and [-0.08, 0) about equally, so the floor plane is their common face,
    # z = -0.08 (the count-weighted mean of the four lowest layer centres is -0.079).
    prior = load_prior(real_map("geb079.bt"))
    assert prior.floor_z == pytest.approx(-0.08, abs=0.08)
    assert prior.grid.resolution == pytest.approx(0.08)
    # The corridor along y ≈ 0 is free from x = -5 to 27 m.
    g = prior.grid
    cells = g.world_to_cell(np.c_[np.linspace(-5, 27, 50), np.zeros(50)])
    assert np.mean(g.data[cells[:, 1], cells[:, 0]] == FREE) > 0.9


def test_floor_of_fr078(real_map, caplog):
    # By hand: the map is tilted by ~1.1°, the floor's height varies over -0.5 … 0 m; the
    # median of the lowest occupied voxel in 1 m blocks is mostly -0.28 … -0.23 m, and the
    # most common column floor layer is [-0.25, -0.20). The loader warns that it is not level.
    with caplog.at_level("WARNING"):
        prior = load_prior(real_map("fr_078_tidyup.bt"))
    assert prior.floor_z == pytest.approx(-0.25, abs=0.1)
    assert "not level" in caplog.text


@pytest.fixture(scope="module")
def sample_hall(tmp_path_factory):
    from ess.world.build import build_world
    from ess.world.sample_hall import factory_hall

    layout = factory_hall()
    out = tmp_path_factory.mktemp("hall") / "hall"
    build_world(layout, out, density=300.0, progress=False)  # coarse cloud, same voxels
    return layout, out


def test_sample_hall_world_folder(sample_hall):
    layout, folder = sample_hall
    prior = load_prior(folder)
    assert prior.kind == "3d" and prior.source == folder
    assert prior.floor_z == pytest.approx(0.0, abs=0.1)
    # The start comes from truth.npz: the centre of the layout start's voxel.
    assert prior.start_xy == pytest.approx(layout.start, abs=prior.resolution)
    g = prior.grid
    # A surface model has no free voxels: every cell without an obstacle in the band is free.
    assert g.count(UNKNOWN) == 0 and g.count(FREE) > 0.5 * g.width * g.height
    c = g.world_to_cell(np.array([prior.start_xy]))[0]
    assert g.data[c[1], c[0]] == FREE
    assert g.data[2:-2, 0].min() == OCCUPIED and g.data[0, 2:-2].min() == OCCUPIED  # shell walls
    assert load_prior(folder, start=(5, 6)).start_xy == (5.0, 6.0)
