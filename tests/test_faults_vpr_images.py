"""Images of VPR-dataset folders and plain image folders: a cut, corrupt or absurdly large file is an error
naming it (or skipped, named, under --skip-bad), and --first-n / --skip-bad apply to every form of frames."""

import re

import cv2
import pandas as pd
import pytest
from test_faults_zones import write_geo_folder
from test_vpr_folder import COMMON, write_foreign_dataset
from vpr_fixtures import street_image

from adfa.core.errors import UserError
from adfa.data.image_files import image_problem, read_image
from vpr_night.cli import main

pytestmark = pytest.mark.usefixtures("one_thread")


def cut(path, share=0.4):
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * share)])


def claim_size(path, height, width):
    """Rewrite a JPEG's frame header to claim another size."""
    data = bytearray(path.read_bytes())
    sof = data.index(b"\xff\xc0")
    data[sof + 5:sof + 9] = height.to_bytes(2, "big") + width.to_bytes(2, "big")
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(("damage", "message"), [
    (cut, "truncated JPEG"),
    (lambda p: cut(p, 0.9), "truncated JPEG (no end-of-image marker"),
    (lambda p: claim_size(p, 60000, 60000), "60000x60000 pixels claimed"),
    (lambda p: p.write_bytes(b"\xff\xd8\xff\xe0\x00\x04ab" + b"garbage" * 9), "corrupt JPEG"),
    (lambda p: p.write_bytes(b"GIF89a"), "not a readable image (neither JPEG nor PNG)"),
])
def test_a_damaged_jpeg_is_named_not_described(tmp_path, capsys, damage, message):
    root = tmp_path / "pitts"
    write_foreign_dataset(root)
    bad = sorted((root / "database").rglob("*.jpg"))[3]
    damage(bad)
    with pytest.raises(UserError, match=re.escape(message)):
        read_image(bad, (32, 32))
    args = ["index", "--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(tmp_path / "w")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"{bad}: {message}" in err and "--skip-bad" in err and "Traceback" not in err
    assert main([*args, "--skip-bad"]) == 0
    out, err = capsys.readouterr()
    assert f"warning: skipped {bad}: {message}" in err and "skipped 1 frame" in out
    refs = pd.read_csv(tmp_path / "w" / "obj-c5" / "index" / "frames.csv")
    assert len(refs) == 19 and bad.name not in set(refs["image"].str.split("/").str[-1])


def test_a_cut_png_of_an_image_folder_is_named_and_skipped(tmp_path, capsys):
    source = write_geo_folder(tmp_path / "day", [0.0, 2.5, 5.0, 7.5], lon=-1.26)
    cut(tmp_path / "day" / "img001.png", 0.5)
    assert image_problem(tmp_path / "day" / "img001.png").startswith("truncated PNG")
    args = ["index", *source, *COMMON, "--workdir", str(tmp_path / "w")]
    assert main(args) == 2
    assert "img001.png: truncated PNG" in capsys.readouterr().err
    assert main([*args, "--skip-bad"]) == 0
    assert "warning: skipped" in capsys.readouterr().err
    assert pd.read_csv(tmp_path / "w" / "obj-c5" / "index" / "frames.csv")["image"].tolist() == \
        ["img000.png", "img002.png", "img003.png"]


def test_first_n_applies_to_vpr_folders_and_traverse_only_flags_are_refused(tmp_path, capsys):
    root = tmp_path / "pitts"
    write_foreign_dataset(root)
    base = ["index", "--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(tmp_path / "w")]
    assert main([*base, "--first-n", "5"]) == 0
    listed = sorted(str(p.relative_to(root / "database")) for p in (root / "database").rglob("*.jpg"))
    assert pd.read_csv(tmp_path / "w" / "obj-c5" / "index" / "frames.csv")["image"].tolist() == listed[:5]
    for flag in (["--spacing", "5"], ["--camera-models", str(tmp_path)], ["--resize-odd-frames"]):
        assert main([*base, *flag]) == 2
        assert f"{flag[0]} does not apply to --dataset vpr-folder" in capsys.readouterr().err
    source = write_geo_folder(tmp_path / "day", [0.0, 2.5], lon=-1.26)
    assert main(["index", *source, *COMMON, "--camera-models", str(tmp_path)]) == 2
    assert "--camera-models does not apply to --images" in capsys.readouterr().err


def test_the_image_check_passes_what_opencv_writes(tmp_path):
    image = street_image(3.0, (48, 64))
    for name in ("a.jpg", "a.png", "a.jpeg"):
        assert cv2.imwrite(str(tmp_path / name), image)
        assert image_problem(tmp_path / name) is None


def test_a_png_claiming_an_absurd_size_is_named_by_every_reader(tmp_path):
    from adfa.data.images import read_png

    path = tmp_path / "frame.png"
    assert cv2.imwrite(str(path), street_image(0.0, (8, 8)))
    data = bytearray(path.read_bytes())
    data[16:24] = (60000).to_bytes(4, "big") * 2          # IHDR width, height
    path.write_bytes(bytes(data))
    for read in (read_png, lambda p: read_image(p, None)):
        with pytest.raises(UserError, match=re.escape(f"{path}: 60000x60000 pixels claimed")):
            read(path)
