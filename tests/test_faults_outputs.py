"""Fault suite, outputs: a second writer of one output stops with the holder's pid (or waits with --wait),
a SIGKILLed writer's litter is swept on the next start and the rerun equals a clean run, and a run folder
whose run never started does not block a rerun."""

import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from data_fixtures import write_traverse
from kill_fixtures import hold_lock, output_files, python_child

from adfa.cli import main as adfa_main
from adfa.core.errors import UserError
from adfa.core.fileio import TEMP_MARK, atomic_path
from adfa.core.locks import locked
from adfa.core.runs import RunDir
from adfa.data import Traverse
from adfa.data.ground_truth import export_gt
from adfa.data.image_files import list_images
from vpr_night.cli import main as vpr_main


@pytest.fixture
def holder():
    """Start a second process holding the lock of an output (a folder, or with folder=False a file)."""
    started = []

    def hold(output: Path, folder: bool = True, seconds: float = 60) -> subprocess.Popen:
        proc = hold_lock(output, folder, seconds)
        started.append(proc)
        return proc

    yield hold
    for proc in started:
        proc.kill()
        proc.wait()


@pytest.mark.parametrize(("main", "argv", "output", "folder"), [
    (vpr_main, ["index", "--traverse", "day", "--workdir", "{out}"], "work", True),
    (vpr_main, ["query", "--traverse", "night", "--workdir", "{out}"], "work", True),
    (adfa_main, ["make-town", "--profile", "tiny", "--out", "{out}"], "town", True),
    (adfa_main, ["export-gt", "--traverse", "{traverse}", "--out", "{out}"], "gt.npz", False),
])
def test_a_second_writer_stops_naming_the_output_and_the_holder(tmp_path, capsys, holder, main, argv, output,
                                                                folder):
    out = tmp_path / output
    traverse, *_ = write_traverse(tmp_path / "t", n=4, scene_boxes=True)
    proc = holder(out, folder)
    assert main([a.format(out=out, traverse=traverse) for a in argv]) == 2
    err = capsys.readouterr().err
    assert f"{out}: in use by another process, pid {proc.pid}" in err and "Traceback" not in err
    assert not out.is_file()


def test_a_run_folder_has_one_writer(tmp_path, holder):
    proc = holder(tmp_path / "run")
    with pytest.raises(UserError, match=f"run: in use by another process, pid {proc.pid}"):
        RunDir(tmp_path / "run").start("day-depth", {}, {}, 0, False, preprocessing=None, profile="tiny")
    assert not (tmp_path / "run" / "run.json").exists()


def test_wait_takes_the_output_once_the_holder_exits(tmp_path, holder, capsys):
    proc = holder(tmp_path / "out", seconds=1.5)
    started = time.monotonic()
    with locked(tmp_path / "out", wait=True):
        # the holder released the lock as it exited (at its interpreter's shutdown, which a loaded host can
        # stretch): it ends by itself, after its 1.5 s, not killed
        assert proc.wait(timeout=30) == 0
    assert time.monotonic() - started > 0.5 and f"waiting for pid {proc.pid}" in capsys.readouterr().err


def _kill_inside_atomic_write(target: Path) -> None:
    proc = python_child(f"""
        import os, signal
        from adfa.core.fileio import atomic_path
        with atomic_path({str(target)!r}) as tmp:
            tmp.write_bytes(b"")
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    assert proc.wait() == -signal.SIGKILL


def test_a_killed_atomic_write_leaves_a_temporary_that_the_next_writer_sweeps(tmp_path):
    nested = tmp_path / "town" / ".night-test.partial" / "stereo" / "left"
    _kill_inside_atomic_write(nested / "1.png")
    litter = list(nested.iterdir())
    assert len(litter) == 1 and TEMP_MARK in litter[0].name and litter[0].stat().st_size == 0
    other = tmp_path / "town" / ".town-partial.json"  # a dot-file that is no temporary stays
    other.write_text("{}")
    with locked(tmp_path / "town"):
        pass
    assert not any(nested.iterdir()) and other.exists()


def test_image_folder_listing_ignores_a_killed_writers_temporaries(tmp_path):
    with atomic_path(tmp_path / "a.png") as tmp:
        tmp.write_bytes(b"png")
    _kill_inside_atomic_write(tmp_path / "b.png")
    assert [p.name for p in list_images(tmp_path)] == ["a.png"]


@pytest.mark.parametrize("kill_at", [1, 3, 5])
def test_export_gt_killed_at_any_write_then_rerun_equals_a_clean_run(tmp_path, kill_at):
    """SIGKILL on the kill_at-th file write (frames 1 and 3 of 4; 5 = the final .npz), mid-write."""
    folder, *_ = write_traverse(tmp_path / "t", n=4, size=(24, 32), scene_boxes=True)
    export_gt(Traverse(folder), tmp_path / "clean.npz", progress=False)
    out = tmp_path / "gt.npz"
    proc = python_child(f"""
        import os, signal
        import numpy as np
        from adfa.data import Traverse
        from adfa.data.ground_truth import export_gt
        writes, save, savez = [0], np.save, np.savez_compressed

        def dying(write):
            def wrapped(path, *args, **kwargs):
                writes[0] += 1
                if writes[0] == {kill_at}:
                    open(path, "wb").write(b"half")
                    os.kill(os.getpid(), signal.SIGKILL)
                return write(path, *args, **kwargs)
            return wrapped

        np.save, np.savez_compressed = dying(save), dying(savez)
        export_gt(Traverse({str(folder)!r}), {str(out)!r}, progress=False)
    """)
    assert proc.wait() == -signal.SIGKILL, proc.stderr.read()
    assert not out.exists()
    assert any(TEMP_MARK in p.name for p in tmp_path.rglob(".*"))
    export_gt(Traverse(folder), out, progress=False)
    clean, rerun = np.load(tmp_path / "clean.npz"), np.load(out)
    assert np.array_equal(clean["depth"], rerun["depth"]) and np.array_equal(clean["timestamps"],
                                                                               rerun["timestamps"])
    assert not any(TEMP_MARK in p.name for p in tmp_path.rglob(".*"))


def test_a_run_that_never_started_does_not_block_a_rerun(tmp_path, capsys):
    run = RunDir(tmp_path / "run")
    run.start("day-depth", {}, {"steps": 3}, 0, False, preprocessing=None, profile="tiny")  # then failed
    run.start("day-depth", {}, {"steps": 3}, 0, False, preprocessing=None, profile="tiny")
    assert "never started" in capsys.readouterr().out
    run.log({"step": 1})
    with pytest.raises(UserError, match="already holds a run"):
        run.start("day-depth", {}, {"steps": 3}, 0, False, preprocessing=None, profile="tiny")


@pytest.mark.parametrize("kill_at", [1, 100, 390])
def test_make_town_killed_mid_png_then_rerun_equals_a_clean_render(tmp_path, tiny_town, kill_at):
    """SIGKILL half-way through the kill_at-th PNG write of the tiny town's 400 (first traverse, a middle one,
    the last one: night-val-query); the rerun's files equal a clean render's, byte for byte, with no litter."""
    out = tmp_path / "tiny"
    proc = python_child(f"""
        import os, signal
        from adfa.core.fileio import atomic_path
        from adfa.data import layout
        from adfa.town import writer
        writes, real = [0], layout.write_bytes

        def dying(path, data):
            writes[0] += 1
            if writes[0] == {kill_at}:
                with atomic_path(path) as tmp:
                    tmp.write_bytes(data[:len(data) // 2])
                    os.kill(os.getpid(), signal.SIGKILL)
            real(path, data)

        layout.write_bytes = dying
        writer.make_town({str(out)!r}, profile="tiny", seed=0, progress=False)
    """)
    assert proc.wait() == -signal.SIGKILL, proc.stderr.read()
    assert not (out / "town.json").exists() and any(TEMP_MARK in p.name for p in out.rglob(".*"))
    assert adfa_main(["make-town", "--profile", "tiny", "--seed", "0", "--out", str(out)]) == 0
    clean, rerun = output_files(tiny_town), output_files(out)
    assert sorted(rerun) == sorted(clean)
    assert [name for name in clean if clean[name] != rerun[name]] == []
