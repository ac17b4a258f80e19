"""Fault suite, results: recall-curve refuses to put methods queried against other references (or with other
queries) in one table, and the report states which traverses it compares."""

import json
from pathlib import Path

import numpy as np
import pytest

from vpr_night.cli import main
from vpr_night.matches import matches_table


def _index(folder, positions):
    folder.mkdir(parents=True)
    (folder / "frames.csv").write_text("timestamp,northing,easting\n" + "".join(
        f"{t},{n},{e}\n" for t, (n, e) in enumerate(positions)))
    return folder


def _method(tmp_path, name, index_dir, traverse, refs, query_traverse="night"):
    """A matches file of 6 queries, each matched to its nearest reference, with the sidecar `query` writes."""
    queries = np.stack([np.arange(6) * 20.0, np.zeros(6)], axis=1)
    top1 = np.linalg.norm(queries[:, None] - refs[None], axis=2).argmin(axis=1)
    table = matches_table(np.arange(6), queries, np.arange(len(refs)), refs, top1[:, None], np.zeros((6, 1)))
    path = tmp_path / f"{name}.csv"
    table.to_csv(path, index=False)
    path.with_suffix(".json").write_text(json.dumps({
        "method": name, "index_dir": str(index_dir), "reference_traverse": traverse, "database_size": len(refs),
        "query_traverse": query_traverse}))
    return str(path)


@pytest.fixture
def towns(tmp_path):
    day = np.stack([np.arange(30) * 4.0, np.full(30, 2.0)], axis=1)
    other = day + [1000.0, 0.0]                                 # another street, the same traverse name
    return {"day": (_index(tmp_path / "a" / "index", day), day),
            "other": (_index(tmp_path / "b" / "index", other), other)}


@pytest.mark.parametrize(("second", "traverse"), [("other", "day-ref-2"), ("other", "town/day-ref")])
def test_methods_queried_against_other_references_are_refused(tmp_path, towns, capsys, second, traverse):
    ours = _method(tmp_path, "ours-c5", towns["day"][0], "town/day-ref", towns["day"][1])
    theirs = _method(tmp_path, "md2-c5", towns[second][0], traverse, towns[second][1])
    out = tmp_path / "out"
    assert main(["recall-curve", "--matches", ours, theirs, "--out", str(out)]) == 2
    [error] = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert error.startswith("vpr-night recall-curve: error: md2-c5 was queried against other references than "
                            f"ours-c5 (ours-c5: day-ref; md2-c5: {traverse.split('/')[-1]})")
    assert not out.exists()                                     # nothing written


def test_records_without_frames_are_told_apart_by_traverse_and_size(tmp_path, towns, capsys):
    ours = _method(tmp_path, "ours-c5", tmp_path / "gone", "day-ref", towns["day"][1])
    theirs = _method(tmp_path, "md2-c5", tmp_path / "gone", "day-ref", towns["day"][1][:20])
    assert main(["recall-curve", "--matches", ours, theirs, "--out", str(tmp_path / "out")]) == 2
    assert "md2-c5 was queried against other references" in capsys.readouterr().err


def test_the_same_references_named_differently_are_compared(tmp_path, towns, capsys):
    ours = _method(tmp_path, "ours-c5", towns["day"][0], "town/day-ref", towns["day"][1])
    copy = _index(tmp_path / "c" / "index", towns["day"][1])   # another method's index of the same frames
    theirs = _method(tmp_path, "md2-c5", copy, str(tmp_path / "town" / "day-ref"), towns["day"][1])
    out = tmp_path / "out"
    assert main(["recall-curve", "--matches", ours, theirs, "--out", str(out)]) == 0
    summary = json.loads((out / "recall_curve.json").read_text())["methods"]
    assert {(m["reference_traverse"], m["query_traverse"]) for m in summary.values()} == {("day-ref", "night")}
    assert "random retrieval against day-ref" in capsys.readouterr().out


def test_the_report_states_the_traverses_its_records_name():
    from vpr_night.studies.report import _vpr_results

    methods = {"ours-c5": {"recall_at_25m": {k: 0.5 for k in ("1", "5", "10", "20")}, "queries": 6,
                           "reference_traverse": "day-ref-2", "query_traverse": "night-query-2"}}
    text = "\n".join(_vpr_results(Path("/nonexistent"), methods))
    assert "References `day-ref-2` against queries `night-query-2`" in text and "`day-ref`" not in text
