"""Night towns rendered once per test session and shared read-only by the test files that need one; the guard
that no test leaves process-global state changed for the tests after it."""

import os
import warnings

import pytest

STATE_AT_START = pytest.StashKey[dict]()


def pytest_sessionstart(session):
    """Libraries that set environment variables or warnings filters when first imported (scikit-learn: KMP_*,
    OpenCV: LD_LIBRARY_PATH, torch's compiler: TORCHINDUCTOR_CACHE_DIR and a SymPy filter) are imported before
    the first test, so that the guard below sees what tests change."""
    import cv2  # noqa: F401
    import sklearn  # noqa: F401
    import torch._dynamo  # noqa: F401

    session.config.stash[STATE_AT_START] = process_state()


def pytest_collection_finish(session):
    """A test module that changes process state when imported (e.g. `torch.set_num_threads` at module level)
    changes it for every test: refused before any test runs."""
    at_start = session.config.stash[STATE_AT_START]
    at_start.pop("warnings filters")  # pytest's own, set per phase; tests are checked one by one below
    changes = changed_state(at_start, {k: v for k, v in process_state().items() if k in at_start})
    if changes:
        raise pytest.UsageError(f"importing the test modules changed process state: {'; '.join(changes)} "
                                "(use a fixture that restores it, e.g. one_thread)")


def process_state() -> dict:
    """What one test could change for every later one in this process: thread counts of torch and faiss, the
    environment, the working directory, the warnings filters and torch's default dtype and determinism."""
    import faiss
    import torch

    return {"torch threads": torch.get_num_threads(), "faiss threads": faiss.omp_get_max_threads(),
            "environment": {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"},  # pytest's own
            "working directory": os.getcwd(),
            "warnings filters": list(warnings.filters), "torch default dtype": torch.get_default_dtype(),
            "torch deterministic algorithms": torch.are_deterministic_algorithms_enabled()}


def changed_state(before: dict, after: dict) -> list[str]:
    """One line per entry of `process_state` that differs, saying from what to what (environment: the keys)."""
    lines = []
    for key, old in before.items():
        new = after[key]
        if new == old:
            continue
        if key == "environment":
            keys = sorted(k for k in old.keys() | new.keys() if old.get(k) != new.get(k))
            lines.append(f"environment variables {', '.join(keys)}")
        elif key == "warnings filters":
            lines.append(f"warnings filters ({len(old)} before, {len(new)} after)")
        else:
            lines.append(f"{key}: {old!r} -> {new!r}")
    return lines


@pytest.fixture(autouse=True)
def leaves_process_state_unchanged(request):
    """Fails a test that changes process-global state without restoring it (monkeypatch and the fixtures below
    restore theirs before this check runs)."""
    before = process_state()
    yield
    changes = changed_state(before, process_state())
    if changes:
        pytest.fail(f"{request.node.nodeid} left process state changed: {'; '.join(changes)}", pytrace=False)


@pytest.fixture(scope="session")
def tiny_town(tmp_path_factory):
    """The whole tiny town (every traverse at 64x128), as `adfa make-town --profile tiny` writes it."""
    from adfa.town import make_town

    return make_town(tmp_path_factory.mktemp("town") / "tiny", profile="tiny", seed=0, progress=False)


@pytest.fixture(scope="session")
def night_train_128(tmp_path_factory):
    """A town folder holding only night-train of the tiny town, rendered at 128x256 (the demo size).

    Renders one traverse with the writer's per-traverse step (`adfa.town.writer._write_traverse`; the town has
    no public one-traverse call) and writes the town.json fields `load_scene` reads.
    """
    from tqdm import tqdm

    from adfa.core.fileio import write_json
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
