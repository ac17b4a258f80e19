"""benchmarks.bench_index on a tiny generated town: one row per size and kind, real and perturbed rows counted."""

import faiss
import numpy as np

from benchmarks.bench_index import main
from benchmarks.route_town import write_traverse

DIM = 32


def _describe(folder, descriptors, positions, model="m1"):
    write_traverse(folder, descriptors, positions, "obj-c5", model)


def _town(root, rng):
    refs = rng.normal(size=(200, DIM)).astype(np.float32)
    pos = np.stack([np.arange(200) * 2.0, np.zeros(200)], axis=1)
    _describe(root / "town" / "obj-c5" / "index", refs, pos)
    _describe(root / "town" / "obj-c5" / "query", refs[::10] + 0.05 * rng.normal(size=(20, DIM)).astype(np.float32),
              pos[::10] + 1.0)
    _describe(root / "other" / "night-test" / "obj-c5" / "index", rng.normal(size=(150, DIM)).astype(np.float32),
              rng.uniform(0, 400, size=(150, 2)))


def test_rows_per_size_and_kind_with_real_and_perturbed_counts(tmp_path, capsys):
    _town(tmp_path, np.random.default_rng(0))
    plot = tmp_path / "plot.png"
    threads = faiss.omp_get_max_threads()
    main(["--sizes", "600", "300", "--kinds", "exact", "compact", "IVF{nlist},PQ8", "--workdir",
          str(tmp_path / "town"), "--method", "obj-c5", "--distractors", str(tmp_path / "other"), "--threads", "1",
          "--exact-max", "300", "--scratch", str(tmp_path / "scratch"), "--plot", str(plot)])
    assert faiss.omp_get_max_threads() == threads     # --threads holds in the measuring processes only
    out = capsys.readouterr().out
    assert "- 300: 200 real refs + 100 real distractors + 0 perturbed copies of the distractors" in out
    assert "- 600: 200 real refs + 150 real distractors + 250 perturbed copies of the distractors" in out
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in out.splitlines()
            if line.startswith("| 300 ") or line.startswith("| 600 ")]
    assert [(r[0], r[1]) for r in rows] == [(n, k) for n in ("300", "600") for k in ("exact", "compact",
                                                                                      "IVF{nlist},PQ8")]
    exact_300, exact_600 = rows[0], rows[3]
    assert exact_300[10] == "100.0" and exact_300[11] == "0.0" and exact_300[12] == "100.0"
    assert exact_300[13] == "measured" and exact_600[13].startswith("extrapolated from 300") and exact_600[6] == "-"
    assert all(0 <= float(r[12]) <= 100 for r in rows)  # the share of queries whose top-1 is the exact one
    assert float(exact_600[8]) > float(exact_300[8]) and rows[1][4] == "32" and rows[2][4] == "16"
    assert all(0 < float(r[8]) <= float(r[9]) for r in rows)      # median <= p99 latency, in ms
    assert "Targets at 600 references" in out and "- compact: " in out and plot.stat().st_size > 5_000


def test_distractors_of_another_model_are_refused(tmp_path, capsys):
    rng = np.random.default_rng(0)
    _town(tmp_path, rng)
    _describe(tmp_path / "other" / "day-ref" / "obj-c5" / "index", rng.normal(size=(5, DIM)).astype(np.float32),
              np.zeros((5, 2)), model="m2")
    main(["--sizes", "300", "--workdir", str(tmp_path / "town"), "--method", "obj-c5", "--distractors",
          str(tmp_path / "other"), "--scratch", str(tmp_path / "scratch"), "--plot", str(tmp_path / "p.png")])
    out = capsys.readouterr().out
    assert "Not run: " in out and "day-ref/obj-c5/index/descriptors.npy: 32-d descriptors of model m2" in out
