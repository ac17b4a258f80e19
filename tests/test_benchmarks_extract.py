"""benchmarks.bench_extract: a quick run prints one sane row per requested method."""

import torch

from benchmarks.bench_extract import main

METHODS = ("ours-c5", "nv-c5", "obj-c5")


def test_quick_run_prints_a_row_per_method_with_rates_under_peak(capsys):
    threads = torch.get_num_threads()
    main(["--quick", "--size", "32", "64", "--batch-size", "2", "--threads", "1", "--methods", ",".join(METHODS)])
    assert torch.get_num_threads() == threads     # --threads holds inside the run only
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.startswith("| method |"))
    columns = [c.strip() for c in header.strip("|").split("|")]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in out.splitlines()
            if line.startswith("| ") and not line.startswith("| method |")]
    assert [row[0] for row in rows] == list(METHODS)
    for row in rows:
        cell = dict(zip(columns, row, strict=True))
        assert float(cell["fp32 img/s median"]) > 0 and float(cell["peer img/s median"]) > 0
        assert float(cell["bf16 img/s fastest"]) >= float(cell["bf16 img/s median"]) > 0
        # the quick run's peak is two matrix products, measured beside another test worker: on the AVX-512 host
        # of 2026-12-24 the convolutions ran at 113% of it, so the bound only catches a unit error
        assert 0 < float(cell["fp32 share of peak"].rstrip("%")) < 200
        assert cell["bf16 share of peak"] == "-" or float(cell["bf16 share of peak"].rstrip("%")) > 0
        assert float(cell["GFLOP/img"]) > 0 and cell["bf16 vs fp32 (median)"].endswith("x")
    assert "torch " in out and "1 threads" in out and "peak fp32 " in out
