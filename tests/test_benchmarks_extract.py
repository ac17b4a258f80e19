"""benchmarks.bench_extract: a quick run prints one sane row per requested method."""

from benchmarks.bench_extract import main

METHODS = ("ours-c5", "nv-c5", "obj-c5")


def test_quick_run_prints_a_row_per_method_with_rates_under_peak(capsys):
    main(["--quick", "--size", "32", "64", "--batch-size", "2", "--threads", "1", "--methods", ",".join(METHODS)])
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.startswith("| method |"))
    columns = [c.strip() for c in header.strip("|").split("|")]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in out.splitlines()
            if line.startswith("| ") and not line.startswith("| method |")]
    assert [row[0] for row in rows] == list(METHODS)
    for row in rows:
        cell = dict(zip(columns, row, strict=True))
        assert float(cell["img/s median"]) > 0 and float(cell["peer img/s fastest"]) > 0
        assert float(cell["img/s fastest"]) >= float(cell["img/s median"])
        assert 0 < float(cell["share of peak"].rstrip("%")) < 100
        assert float(cell["GFLOP/img"]) > 0 and cell["vs peer (fastest)"].endswith("x")
    assert "torch " in out and "1 threads" in out
