"""Night towns rendered once per test session and shared read-only by the test files that need one."""

import pytest


@pytest.fixture(scope="session")
def tiny_town(tmp_path_factory):
    """The whole tiny town (seven traverses at 64x128), as `adfa make-town --profile tiny` writes it."""
    from adfa.town import make_town

    return make_town(tmp_path_factory.mktemp("town") / "tiny", profile="tiny", seed=0, progress=False)


@pytest.fixture(scope="session")
def night_train_128(tmp_path_factory):
    """A town folder holding only night-train of the tiny town, rendered at 128x256 (the demo size).

    Renders one traverse with the writer's per-traverse step (`adfa.town.writer._write_traverse`; the town has
    no public one-traverse call) and writes the town.json fields `load_scene` reads.
    """
    from tqdm import tqdm

    from adfa.fileio import write_json
    from adfa.town import build_scene
    from adfa.town.profiles import GENERATOR_VERSION, town_config
    from adfa.town.renderer import Renderer
    from adfa.town.writer import _write_traverse

    out = tmp_path_factory.mktemp("town128") / "tiny-128x256"
    config = town_config("tiny", (128, 256))
    scene = build_scene(config, 0, "night-train")
    renderer = Renderer(config.size, config.far, config.shadow_map)
    try:
        with tqdm(disable=True) as bar:
            _write_traverse(out, scene, renderer, False, bar)
    finally:
        renderer.release()
    write_json(out / "town.json", {"seed": 0, "profile": "tiny", "size": list(config.size),
                                   "version": GENERATOR_VERSION, "bayer": False})
    return out


@pytest.fixture(scope="module")
def one_thread():
    """One intra-op torch thread for a module: the 2-core machine is shared, and tiny convolutions gain nothing
    from two. Modules opt in with `pytestmark = pytest.mark.usefixtures("one_thread")`."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
