"""Fault suite, paths: a file where an output folder should be, an output that cannot be written, symbolic links
that lead back to themselves and paths of spaces and non-ASCII letters end in a clear error (exit 2, the file
named, no traceback) or in the same result as plain paths."""

import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from data_fixtures import write_traverse

from adfa.cli import main as adfa_main
from adfa.core.errors import UserError
from adfa.core.fileio import write_json
from vpr_night.cli import main as vpr_main
from vpr_night.matches import matches_table


@pytest.fixture
def traverse(tmp_path):
    folder, stamps, *_ = write_traverse(tmp_path / "t", n=4, scene_boxes=True)
    return folder, stamps


def _refused(capsys, main, argv, *expected):
    """`main(argv)` exits 2 with an error holding every `expected` text, and no traceback."""
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert all(text in err for text in expected) and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(("main", "argv", "output"), [
    (vpr_main, ["index", "--traverse", "{traverse}", "--workdir"], "{file}"),
    (vpr_main, ["query", "--traverse", "{traverse}", "--workdir"], "{file}/sub"),
    (adfa_main, ["export-gt", "--traverse", "{traverse}", "--out"], "{file}/gt.npz"),
    (adfa_main, ["make-town", "--profile", "tiny", "--out"], "{file}/town"),
])
def test_a_file_where_an_output_folder_should_be_is_named(tmp_path, capsys, traverse, main, argv, output):
    file = tmp_path / "notes.txt"
    file.write_text("a file")
    names = {"traverse": traverse[0], "file": file}
    out = output.format(**names)
    _refused(capsys, main, [a.format(**names) for a in argv] + [out], f"{out}: cannot be written as an output",
             f"{file}: a file, where a folder is needed")
    assert file.read_text() == "a file"


@pytest.fixture
def read_only(tmp_path):
    """A folder nobody may write into: mode 555, and immutable where this runs as root (whom modes do not stop)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    immutable = shutil.which("chattr") is not None and subprocess.run(["chattr", "+i", str(folder)],
                                                                       capture_output=True).returncode == 0
    try:
        (folder / "probe").touch()
    except OSError:
        yield folder
    else:
        pytest.skip("cannot make a folder read-only here")
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.chmod(0o755)


def test_an_output_that_cannot_be_written_is_named(capsys, traverse, read_only):
    _refused(capsys, vpr_main, ["index", "--traverse", traverse[0], "--workdir", read_only],
             f"{read_only}: cannot be written as an output folder", f"{read_only / '.lock'}: ")
    _refused(capsys, adfa_main, ["export-gt", "--traverse", traverse[0], "--out", read_only / "gt.npz"],
             f"{read_only / 'gt.npz'}: cannot be written as an output file")
    with pytest.raises(UserError, match=f"{read_only / 'x.json'}: cannot be written "):
        write_json(read_only / "x.json", {})
    assert not any(read_only.iterdir())


def test_symbolic_link_loops_are_named(tmp_path, capsys, traverse):
    folder, stamps = traverse
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    _refused(capsys, vpr_main, ["index", "--traverse", folder, "--workdir", loop],
             f"{loop}: a symbolic link that leads back to itself")
    image = folder / "stereo" / "left" / f"{stamps[1]}.png"
    image.unlink()
    image.symlink_to(image)
    out = tmp_path / "gt.npz"
    _refused(capsys, adfa_main, ["export-gt", "--traverse", folder, "--out", out],
             f"{image}: unreadable image (Too many levels of symbolic links)", "--skip-bad")
    assert adfa_main(["export-gt", "--traverse", str(folder), "--out", str(out), "--skip-bad"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("skipped 1 frame: 1 unreadable image")
    assert list(np.load(out)["timestamps"]) == [stamps[0], *stamps[2:]]
    timestamps = folder / "stereo.timestamps"
    timestamps.unlink()
    timestamps.symlink_to(timestamps)
    _refused(capsys, adfa_main, ["export-gt", "--traverse", folder, "--out", out],
             f"{timestamps}: Too many levels of symbolic links")


def test_paths_of_spaces_and_other_scripts_give_the_same_results(tmp_path, traverse):
    """export-gt and recall-curve from and into such paths write what they write from and into plain ones."""
    rng = np.random.default_rng(0)
    table = matches_table(np.arange(5), rng.uniform(0, 40, (5, 2)), np.arange(8), rng.uniform(0, 40, (8, 2)),
                          rng.integers(0, 8, (5, 3)), rng.uniform(0, 1, (5, 3)))
    written = []
    for traverse_dir, gt, matches, curve in (("plain/t", "gt.npz", "m/c5.csv", "curve"),
                                             ("ü dir/trajet ñ", "夜 night/gt é.npz", "matches é/c5.csv", "曲线 c")):
        shutil.copytree(traverse[0], tmp_path / traverse_dir)
        assert adfa_main(["export-gt", "--traverse", str(tmp_path / traverse_dir), "--out", str(tmp_path / gt)]) == 0
        (tmp_path / matches).parent.mkdir(parents=True)
        table.to_csv(tmp_path / matches, index=False)
        assert vpr_main(["recall-curve", "--matches", str(tmp_path / matches), "--out", str(tmp_path / curve),
                         "--bootstrap", "100"]) == 0
        written.append((np.load(tmp_path / gt), pd.read_csv(tmp_path / curve / "recall_curve.csv")))
    (plain_gt, plain_curve), (odd_gt, odd_curve) = written
    assert all(np.array_equal(plain_gt[k], odd_gt[k]) for k in ("depth", "timestamps"))
    pd.testing.assert_frame_equal(plain_curve, odd_curve)
