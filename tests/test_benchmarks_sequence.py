"""benchmarks.bench_sequence on a tiny generated town: four rows per size, the candidates' loss and targets."""

import numpy as np
from test_benchmarks_index import _town

from benchmarks.bench_sequence import main


def test_rows_per_size_with_the_loss_against_exhaustive(tmp_path, capsys):
    _town(tmp_path, np.random.default_rng(0))
    main(["--sizes", "400", "250", "--workdir", str(tmp_path / "town"), "--method", "obj-c5", "--distractors",
          str(tmp_path / "other"), "--threads", "1", "--length", "3", "--candidates", "250", "--index", "exact",
          "--scratch", str(tmp_path / "scratch")])
    out = capsys.readouterr().out
    assert "- 250: 200 real refs + 50 real distractors + 0 perturbed copies of the distractors" in out
    assert "velocity 8.00-12.00 (moves 16, 17, " in out     # queries every 20 m, references every 2 m
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in out.splitlines()
            if line.startswith("| 250 ") or line.startswith("| 400 ")]
    assert [(r[0], r[1].split(" (")[0]) for r in rows] == [
        (n, s) for n in ("250", "400") for s in ("single image, exact", "single image, `Flat`", "exhaustive",
                                                "top 250 of `Flat`")]
    single, index_single, exhaustive, candidates = rows[:4]
    assert index_single[3] == single[3]
    assert single[2] == "-" and float(exhaustive[2]) > 0 and float(candidates[2]) > 0
    assert candidates[4] == "0.0" and candidates[5] == "100.0"    # K = N: the exhaustive search itself
    assert float(rows[7][4]) >= -100 and "Targets at 400 references with candidates" in out
