"""evaluate(): the golden value of the issue against its independent NumPy computation (in this
file), the API's shapes, and bad input."""

import numpy as np
import pytest

import lidarplace as lp
from lidarplace.errors import InputError
from lidarplace.evaluate import Evaluator

CORNERS = [(1.5, 1, 1.835), (1.5, -1, 1.835), (-1.5, 1, 1.835), (-1.5, -1, 1.835)]


# --- an independent computation of the golden value -------------------------------------------
# The test box 3 x 2 x 1.8 m, four thesis sensors 0.035 m (half a body) above its roof corners.

BOX_LO, BOX_HI = np.array([-1.5, -1.0, 0.0]), np.array([1.5, 1.0, 1.8])


def thesis_directions():
    """(66560, 3) unit rays of the thesis LiDAR (README, Definitions: Rays): 128 elevations from
    -30 to +20 deg inclusive, floor(4e6 / (60 * 128)) = 520 azimuths at q * 360 / 520."""
    elevation = np.radians(np.linspace(-30.0, 20.0, 128))
    azimuth = 2 * np.pi * np.arange(4_000_000 // (60 * 128)) / (4_000_000 // (60 * 128))
    e, a = np.meshgrid(elevation, azimuth, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)


def hits_box(o, d, t_max):
    """Whether each ray o + t d (0 < t < t_max) passes through the box: the slab test."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (BOX_LO - o) / d, (BOX_HI - o) / d
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return (near <= far) & (far > 0) & (near < t_max)


def hits_body(o, d, centre, t_max, radius=0.05, half_height=0.035):
    """Whether each ray passes through a sensor body: a vertical cylinder (side or caps) at ``centre``."""
    rel = o[:2] - centre[:2]
    a = (d[:, :2] ** 2).sum(axis=1)
    b = 2 * d[:, :2] @ rel
    c = rel @ rel - radius ** 2
    disc = b * b - 4 * a * c
    hit = np.zeros(len(d), dtype=bool)
    root = np.sqrt(np.maximum(disc, 0.0))
    for t in ((-b - root) / (2 * a), (-b + root) / (2 * a)):  # the side
        z = o[2] + t * d[:, 2]
        hit |= (disc > 0) & (t > 0) & (t < t_max) & (np.abs(z - centre[2]) <= half_height)
    for cap in (centre[2] - half_height, centre[2] + half_height):  # the two caps
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (cap - o[2]) / d[:, 2]
        p = o[:2] + t[:, None] * d[:, :2]
        hit |= (t > 0) & (t < t_max) & (((p - centre[:2]) ** 2).sum(axis=1) <= radius ** 2)
    return hit


def reference_corners_score(corners, radius=10.0, height=4.0, cell=0.2, k=4, max_range=15.0, bodies=True):
    """%LO_k of thesis sensors at ``corners`` on the test box, and what each sees ((k, 314, 20) bool),
    from the README's definitions with nothing of lidarplace: rays in closed form, the wall, the
    range, the box by the slab test, the other sensors' bodies as finite cylinders, cells by azimuth
    atan2(y, x) and height, and the base-2 metric. ``bodies=False``: no body shadows."""
    d = thesis_directions()
    n_a, n_h = round(2 * np.pi * radius / cell), round(height / cell)
    seen = np.zeros((len(corners), n_a, n_h), dtype=bool)
    for s, o in enumerate(np.asarray(corners, dtype=float)):
        # Where each ray meets the wall x^2 + y^2 = r^2 (the origin is inside, so the larger root).
        a = (d[:, :2] ** 2).sum(axis=1)
        b = 2 * d[:, :2] @ o[:2]
        c = o[:2] @ o[:2] - radius ** 2
        t = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
        p = o + t[:, None] * d
        ok = (t <= max_range) & (p[:, 2] >= 0) & (p[:, 2] <= height) & ~hits_box(o, d, t)
        for other in np.asarray(corners, dtype=float) if bodies else ():
            if not np.array_equal(other, o):
                ok &= ~hits_body(o, d, other, t)
        phi = np.mod(np.arctan2(p[ok, 1], p[ok, 0]), 2 * np.pi)
        i = np.minimum((phi / (2 * np.pi) * n_a).astype(int), n_a - 1)
        j = np.minimum((p[ok, 2] / cell).astype(int), n_h - 1)
        seen[s, i, j] = True
    m = np.minimum(seen.sum(axis=0), k)
    scores = np.where(m > 0, (2 - 0.5 ** (m - 1)) / (2 - 0.5 ** (k - 1)), 0.0)
    return scores.mean(), seen


@pytest.fixture(scope="module")
def reference():
    return reference_corners_score(CORNERS)


def test_the_reference_is_the_readme_figure(reference):
    score, seen = reference
    assert score == pytest.approx(0.96450, abs=5e-6)  # README: optimizers' best, 0.96450
    assert seen.shape == (4, 314, 20) and 0.85 < seen.mean() < 0.95  # each corner sees most of the wall


def test_golden_box_four_roof_corners(reference):
    result = lp.evaluate("box", CORNERS, lidar="thesis")
    score, seen = reference
    assert result.score == pytest.approx(score, abs=1e-4)
    assert (result.visibility != seen).mean() < 1e-3  # cell by cell, grazing rays aside
    assert result.k == 4
    assert result.counts.shape == (314, 20)
    assert result.visibility.shape == (4, 314, 20)
    assert np.array_equal(result.counts, result.visibility.sum(axis=0))
    assert set(result.timings) >= {"visibility", "total"}


def test_golden_with_the_embreex_back_end(reference):
    result = lp.evaluate("box", CORNERS, lidar="thesis", backend="embreex")
    score, seen = reference
    assert result.score == pytest.approx(score, abs=1e-4)
    assert (result.visibility != seen).mean() < 1e-3


def test_without_bodies_the_reference_sees_more(reference):
    """The bodies' shadows are in the golden value: without them the score rises, as in the reference."""
    score, _ = reference
    free_score, free_seen = reference_corners_score(CORNERS, bodies=False)
    free = lp.evaluate("box", CORNERS, occlude_bodies=False)
    assert free.score > score and free_score > score
    assert free.score == pytest.approx(free_score, abs=1e-4)
    assert (free.visibility != free_seen).mean() < 1e-3


def test_symmetric_corners_see_equally_much():
    cov = lp.evaluate("box", CORNERS).per_sensor_coverage
    assert np.allclose(cov, cov[0])
    assert 0.8 < cov[0] < 0.95


def test_adding_a_sensor_never_shrinks_the_covered_set():
    ev = Evaluator("box")
    three = ev.evaluate([lp.Mount(*c) for c in CORNERS[:3]])
    four = ev.evaluate([lp.Mount(*c) for c in CORNERS])
    assert not ((three.counts > 0) & (four.counts == 0)).any()


def test_to_dict_has_the_documented_keys():
    d = lp.evaluate("box", CORNERS[:2]).to_dict()
    assert {"score", "k", "grid", "mounts", "lidar"} <= set(d)
    assert d["grid"] == [314, 20] and d["lidar"] == "thesis"


def test_metric_variants_and_sectors_through_the_api():
    base = lp.evaluate("box", CORNERS)
    binary = lp.evaluate("box", CORNERS, weighting="binary")
    assert binary.score == pytest.approx((base.counts >= 1).mean())
    strict = lp.evaluate("box", CORNERS, weighting="binary", threshold=4)
    assert strict.score == pytest.approx((base.counts >= 4).mean())
    only = {"front": 0, "back": 0, "left": 0, "right": 0}
    front = lp.evaluate("box", CORNERS, sectors={**only, "front": 1})
    back = lp.evaluate("box", CORNERS, sectors={**only, "back": 1})
    # By hand: the base-2 cell scores averaged over the columns whose centre lies within 45 deg of +x.
    centre = (np.arange(314) + 0.5) * 360 / 314
    m = np.minimum(base.counts, 4)
    cell = np.where(m > 0, (2 - 0.5 ** (m - 1)) / (2 - 0.5 ** 3), 0.0)
    assert front.score == pytest.approx(cell[(centre < 45) | (centre >= 315)].mean())
    assert back.score == pytest.approx(front.score)  # the corners are symmetric front to back


def test_multires_score_is_normalised():
    ev = Evaluator("box", "carla-default")
    mr = ev.multires([lp.Mount(*c) for c in CORNERS], grids=(120, 180, 240))
    assert len(mr["scores"]) == 3 and 0 <= mr["area"] <= 1
    assert min(mr["scores"]) <= mr["area"] <= max(mr["scores"])


def test_sensor_inside_the_vehicle_is_refused():
    with pytest.raises(InputError, match="inside the vehicle"):
        lp.evaluate("box", [(0, 0, 1.0)])
    with pytest.raises(InputError, match="outside the test cylinder"):
        lp.evaluate("box", [(12, 0, 1.0)])


def test_wrong_number_of_models():
    with pytest.raises(InputError, match="2 LiDAR models given for 1 mounts"):
        lp.evaluate("box", [(0, 0, 2)], lidar=["thesis", "vlp16"])


def test_nan_vertices_are_refused():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]])
    with pytest.raises(InputError, match="NaN"):
        lp.Vehicle("bad", v, np.array([[0, 1, 2]]))


def test_evaluator_pickles_without_its_scene():
    import pickle

    ev = Evaluator("box", "carla-default")
    ev.evaluate([lp.Mount(0, 0, 2)])
    clone = pickle.loads(pickle.dumps(ev))
    assert clone.evaluate([lp.Mount(0, 0, 2)]).score == ev.evaluate([lp.Mount(0, 0, 2)]).score
