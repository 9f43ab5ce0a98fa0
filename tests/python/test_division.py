"""Model division into parts (§3.4.7)."""

import numpy as np
import pytest
from ess.planning.division import PART_MODES, PartMode, divide, part_of, part_sizes


def balanced(sizes, tol=0.10):
    return sizes.min() > 0 and (sizes.max() - sizes.min()) <= tol * sizes.mean()


def check_strips(labels, axis):
    """Labels never decrease along the strip axis (whole strips, one-step boundaries)."""
    lab = labels if axis == 1 else labels.T
    for row in lab:
        vals = row[row >= 0]
        assert np.all(np.diff(vals) >= 0)


def rectangle():
    m = np.zeros((40, 90), dtype=bool)
    m[5:35, 3:87] = True
    return m


def l_shape():
    m = np.zeros((60, 80), dtype=bool)
    m[0:60, 0:20] = True  # tall leg
    m[40:60, 0:80] = True  # long foot
    return m


@pytest.mark.parametrize("make", [rectangle, l_shape])
@pytest.mark.parametrize("k", [1, 2, 3, 4, 7])
def test_parts_cover_free_cells_and_are_balanced(make, k):
    m = make()
    labels = divide(m, k)
    assert labels.shape == m.shape
    assert np.all((labels >= 0) == m)
    assert set(np.unique(labels[m])) == set(range(k))
    sizes = part_sizes(labels, k)
    assert sizes.sum() == m.sum() and balanced(sizes)
    check_strips(labels, axis=1)  # both shapes are wider than tall


def test_strips_follow_the_longer_axis():
    m = rectangle().T  # now taller than wide: strips stacked along y
    labels = divide(m, 3)
    check_strips(labels, axis=0)
    assert balanced(part_sizes(labels, 3))
    # The first rows are part 0, the last part 2.
    assert set(labels[5][labels[5] >= 0]) == {0} and set(labels[86][labels[86] >= 0]) == {2}


def test_obstacles_inside_and_disconnected_areas():
    rng = np.random.default_rng(0)
    m = rng.random((50, 120)) < 0.6
    m[:, 60] = False  # a wall splitting the hall
    labels = divide(m, 5)
    assert np.all((labels >= 0) == m) and balanced(part_sizes(labels, 5), tol=0.01)


def test_k_one_is_trivial():
    m = l_shape()
    labels = divide(m, 1)
    assert np.all(labels[m] == 0) and np.all(labels[~m] == -1)


def test_k_larger_than_free_columns():
    m = np.zeros((10, 10), dtype=bool)
    m[2:8, 3:6] = True  # 6 rows x 3 columns: the longer axis is y, 6 rows
    assert part_sizes(divide(m, 6), 6).tolist() == [3] * 6
    with pytest.raises(ValueError, match="only 6 rows"):
        divide(m, 7)
    m = np.zeros((5, 10), dtype=bool)
    m[1:3, 2:6] = True
    with pytest.raises(ValueError, match="only 4 columns"):
        divide(m, 5)


def test_bad_input():
    with pytest.raises(ValueError, match="no free cell"):
        divide(np.zeros((4, 4), dtype=bool), 2)
    with pytest.raises(ValueError, match="k"):
        divide(rectangle(), 0)
    with pytest.raises(ValueError, match="2-D"):
        divide(np.ones(5, dtype=bool), 1)


def test_part_of_cells():
    labels = divide(rectangle(), 2)
    cells = np.array([[3, 5], [86, 34], [0, 0], [-1, 3], [90, 10], [45, 20]])
    got = part_of(labels, cells)
    assert got[:5].tolist() == [0, 1, -1, -1, -1]
    assert got[5] in (0, 1)
    assert part_of(labels, np.zeros((0, 2), dtype=int)).shape == (0,)


def test_part_modes():
    assert PART_MODES == ("merged", "sequential")
    assert PartMode("sequential") is PartMode.SEQUENTIAL and PartMode.MERGED == "merged"
    assert "last part" in PartMode.__doc__ and "restricted" in PartMode.__doc__
