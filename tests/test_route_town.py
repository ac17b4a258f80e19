"""benchmarks.route_town: a generated route whose descriptors change smoothly, queries that are noisy copies of
consecutive references at their positions, and distractor routes, in the layout the city benchmarks read."""

import numpy as np
import pytest

from adfa.core.errors import UserError
from benchmarks.city_data import assemble, load_distractors, load_town
from benchmarks.route_town import route_descriptors, write_route_town


def test_the_route_is_an_ar1_process_of_unit_variance():
    x = route_descriptors(np.random.default_rng(0), 400, 256, 0.9)
    assert x.dtype == np.float32 and x.var() == pytest.approx(1.0, rel=0.1)
    lag1 = (x[1:] * x[:-1]).mean() / (x * x).mean()
    lag10 = (x[10:] * x[:-10]).mean() / (x * x).mean()
    assert lag1 == pytest.approx(0.9, abs=0.03) and lag10 == pytest.approx(0.9 ** 10, abs=0.05)


def test_the_town_reads_back_with_queries_nearest_their_own_places(tmp_path):
    write_route_town(tmp_path, dim=64, refs=120, queries=30, noise=0.3, distractor_routes=2, method="m")
    town = load_town(tmp_path / "town", "m")
    assert town.refs.shape == (120, 64) and town.queries.shape == (30, 64)
    assert np.array_equal(town.query_pos, town.ref_pos[50:80])
    nearest = ((town.queries[:, None] - np.asarray(town.refs)[None]) ** 2).sum(-1).argmin(1)
    assert (nearest == np.arange(50, 80)).mean() > 0.9          # little noise: each query finds its own place
    distractors = load_distractors([tmp_path / "other"], "m", town.meta)
    assert [len(a) for _, a in distractors] == [120, 120]


def test_queries_beyond_the_route_are_refused(tmp_path):
    with pytest.raises(UserError, match="--queries 80"):
        write_route_town(tmp_path, dim=8, refs=100, queries=80)


def test_other_settings_rewrite_the_folder_instead_of_reusing_it(tmp_path):
    write_route_town(tmp_path, dim=16, refs=60, queries=5, noise=0.1, distractor_routes=0, method="m")
    first = load_town(tmp_path / "town", "m").queries.copy()
    write_route_town(tmp_path, dim=16, refs=60, queries=5, noise=5.0, distractor_routes=0, method="m")
    assert np.abs(load_town(tmp_path / "town", "m").queries - first).mean() > 1


def test_the_city_databases_copies_are_no_nearer_the_queries_than_their_sources(tmp_path):
    """The copies' noise is drawn from streams of their own: none carries a query's noise towards it."""
    write_route_town(tmp_path, dim=64, refs=60, queries=5, noise=3.0, distractor_routes=1, method="m")
    town = load_town(tmp_path / "town", "m")
    db = assemble(tmp_path / "scratch", town, load_distractors([tmp_path / "other"], "m", town.meta), 320)
    store = np.asarray(db.store(320))
    copies, sources = store[120:], store[60 + np.arange(200) % 60]
    def d2(x):
        return ((town.queries[:, None] - x[None]) ** 2).sum(-1)
    # d2(copy) - d2(source) = |e|^2 - 2 <q - s, e>, e the copy's noise: 5 sigma of that cross term, at most
    bound = 5 * 2 * np.sqrt(d2(sources).max()) * db.noise_norm / np.sqrt(64)
    assert (d2(copies) - d2(sources)).min() > -bound
