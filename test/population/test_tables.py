"""population.tables: the shapes a population draws, and their tables made ready."""

from meteorot_ros.physics import drag
from meteorot_ros.physics.body import load_body
from meteorot_ros.population import tables
from meteorot_ros.population.meteoroid import draw_meteoroid, draw_shape_index
from meteorot_ros.resources import shapes_directory, tables_directory


class _Sampler:
    def sample(self, rng):
        return 1.0, 0.0


def test_the_shape_draw_is_the_meteoroids_first_draw():
    for i in range(50):
        assert draw_shape_index(7, 2, i, 36) == draw_meteoroid(7, 2, i, 36, _Sampler()).shape_index
    assert tables.needed_shapes(7, 2, 0, 50, 36) == sorted(
        {draw_shape_index(7, 2, i, 36) for i in range(50)})


def test_prepare_reports_shipped_tables_and_builds_nothing(tmp_path):
    shapes = [("gravel", p) for p in sorted((shapes_directory() / "gravel").glob("*.ply"))]
    seen = []
    counts = tables.prepare(shapes, [0, 3], size=0.01, density=1600.0, shadowing=True,
                            resolution=drag.DEFAULT_TABLE_RESOLUTION, cache_dir=tmp_path,
                            search=(tables_directory(),),
                            on_table=lambda name, source: seen.append((name, source)))
    assert counts == {"shipped": 2, "cached": 0, "built": 0}
    assert seen == [("gravel_01", "shipped"), ("gravel_04", "shipped")]
    assert not list(tmp_path.iterdir())
    body = load_body(shapes[0][1], 0.01)
    assert drag.DirectionTable.find(body, True, tmp_path) is None
