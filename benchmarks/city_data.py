"""The index benchmark's database: a night town's real reference descriptors first, then real distractors
(descriptors of other towns' traverses, i.e. other seeds, by the same method and model), then perturbed copies of
those distractors up to the size asked for. Written once as a memory-mapped `.npy` (the float store re-ranking
reads); every smaller size is a prefix of it.

A copy is its source plus Gaussian noise whose norm is half the median distance between a source and its
nearest other source (so copies are new points, not duplicates), and it inherits its source's position: NaN for
a distractor (another town: never within 25 m of a query), the reference's own where there are no distractors
and the references themselves are copied.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, write_json
from vpr_night.store import hash_key, load_descriptors

BLOCK = 4096
DEFAULT_DISTRACTORS = Path("runs/vpr-distractors")


@dataclasses.dataclass
class Town:
    """The real references and queries of one `vpr-night index` + `query` workdir."""
    refs: np.ndarray
    ref_pos: np.ndarray
    queries: np.ndarray
    query_pos: np.ndarray
    meta: dict


def _positions(folder: Path) -> np.ndarray:
    import pandas as pd

    return pd.read_csv(folder / "frames.csv")[["northing", "easting"]].to_numpy(dtype=np.float64)


def load_town(workdir: Path, method: str) -> Town:
    folders = [workdir / method / "index", workdir / method / "query"]
    for folder in folders:
        if not (folder / "descriptors.npy").is_file():
            raise UserError(f"{folder}: no descriptors (run `vpr-night index` and `vpr-night query --method "
                            f"{method} --workdir {workdir}` first)")
    (refs, meta), (queries, _) = (load_descriptors(f, mmap=True) for f in folders)
    return Town(refs, _positions(folders[0]), np.asarray(queries, dtype=np.float32), _positions(folders[1]), meta)


def load_distractors(dirs: list[Path], method: str, meta: dict) -> list[tuple[Path, np.ndarray]]:
    """Every `<dir>/**/<method>/*/descriptors.npy` (memory-mapped), checked to come from the town's model and
    preprocessing (a reference map's distractors are day images described as references are)."""
    found = []
    for path in sorted(p for d in dirs for p in Path(d).glob(f"**/{method}/*/descriptors.npy")):
        array, other = load_descriptors(path.parent, mmap=True)
        theirs, mine = ((m["parts"]["model"], m["parts"]["preprocessing"], m["dim"]) for m in (other, meta))
        if mine != theirs:
            raise UserError(f"{path}: {other['dim']}-d descriptors of model {other['parts']['model']} "
                            f"(preprocessing {other['parts']['preprocessing']}), but the town's are {meta['dim']}-d "
                            f"of {meta['parts']['model']} ({meta['parts']['preprocessing']}); describe both alike")
        found.append((path, array))
    if dirs and not found:
        raise UserError(f"no {method} descriptors under {', '.join(map(str, dirs))}")
    return found


@dataclasses.dataclass(frozen=True)
class Database:
    """A memory-mapped store of `len(positions)` rows: `n_refs` references, `n_real` real distractors, then
    perturbed copies of `copies_of` ("distractors" or "references") with noise of norm `noise_norm`."""
    path: Path
    positions: np.ndarray
    n_refs: int
    n_real: int
    copies_of: str
    noise_norm: float

    def store(self, n: int) -> np.ndarray:
        return np.load(self.path, mmap_mode="r")[:n]

    def composition(self, n: int) -> str:
        real = min(self.n_real, n - self.n_refs)
        return (f"{self.n_refs:,} real refs + {real:,} real distractors + {n - self.n_refs - real:,} "
                f"perturbed copies of the {self.copies_of}")


def _noise_norm(sources: np.ndarray, rng) -> float:
    from vpr_night.exact import exact_search

    probe = np.asarray(sources[rng.choice(len(sources), min(1000, len(sources)), replace=False)], dtype=np.float32)
    dist, _ = exact_search(probe, probe, 2)
    return 0.5 * float(np.median(dist[:, 1]))


def _copy_in(store, arrays, start: int, stop: int) -> None:
    """Rows `start`..`stop` of `store` from the concatenation of `arrays`, one block at a time."""
    for array in arrays:
        for lo in range(0, min(len(array), stop - start), BLOCK):
            chunk = np.asarray(array[lo:min(len(array), stop - start, lo + BLOCK)], dtype=np.float32)
            store[start:start + len(chunk)] = chunk
            start += len(chunk)


def assemble(out_dir: Path, town: Town, distractors: list[tuple[Path, np.ndarray]], size: int,
             seed: int = 0) -> Database:
    """The database of `size` rows in `out_dir` (reused when the same sources, size and seed made it before)."""
    n_refs, dim = town.refs.shape
    if size < n_refs:
        raise UserError(f"--sizes {size}: smaller than the town's {n_refs} references")
    n_real = min(size - n_refs, sum(len(a) for _, a in distractors))
    n_copies = size - n_refs - n_real
    src_lo, src_hi = (n_refs, n_refs + n_real) if n_real else (0, n_refs)
    copy_source = src_lo + np.arange(n_copies) % (src_hi - src_lo)
    positions = np.concatenate([town.ref_pos, np.full((n_real, 2), np.nan)])
    positions = np.concatenate([positions, positions[copy_source]])
    key = hash_key({"town": town.meta["key"], "distractors": [str(p) for p, _ in distractors], "size": size,
                    "seed": seed})
    path, info_path = out_dir / f"db-{key}.npy", out_dir / f"db-{key}.json"
    if not (info_path.is_file() and path.is_file()):
        with atomic_path(path) as tmp:
            store = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.float32, shape=(size, dim))
            _copy_in(store, [town.refs], 0, n_refs)
            _copy_in(store, [a for _, a in distractors], n_refs, n_refs + n_real)
            noise_norm = _noise_norm(store[src_lo:src_hi], np.random.default_rng(seed)) if n_copies else 0.0
            for block, lo in enumerate(range(0, n_copies, BLOCK)):
                rows = copy_source[lo:lo + BLOCK]
                noise = np.random.default_rng([seed, block]).standard_normal((len(rows), dim), dtype=np.float32)
                store[n_refs + n_real + lo:][:len(rows)] = store[rows] + noise_norm / np.sqrt(dim) * noise
            store.flush()
            del store
        write_json(info_path, {"noise_norm": noise_norm})
    return Database(path, positions, n_refs, n_real, "distractors" if n_real else "references",
                    json.loads(info_path.read_text())["noise_norm"])


def add_town_flags(parser, scratch: Path, scratch_help: str) -> None:
    """The flags of a benchmark on a town's descriptors and distractors: --workdir, --method, --distractors,
    --queries, --scratch, --seed."""
    parser.add_argument("--workdir", type=Path, default=Path("runs/vpr"), help="the town's cached descriptors")
    parser.add_argument("--method", default="ours-c5")
    parser.add_argument("--distractors", type=Path, nargs="*",
                        help="folders holding <method> descriptors of other towns' traverses (default: "
                             f"{DEFAULT_DISTRACTORS} where it exists)")
    parser.add_argument("--queries", type=int, help="use the first N queries (default: all)")
    parser.add_argument("--scratch", type=Path, default=scratch, help=scratch_help)
    parser.add_argument("--seed", type=int, default=0)


def report(title: str, module: str, argv: list[str] | None, args, run) -> None:
    """Print a benchmark's Markdown section: `title`, the command, then `run(args)`'s lines ("Not run: ..." on a
    UserError, such as a town not described yet)."""
    import shlex

    if args.distractors is None:
        args.distractors = [DEFAULT_DISTRACTORS] if DEFAULT_DISTRACTORS.is_dir() else []
    print(f"## {title}\n")
    command = " ".join([f"python -m benchmarks.{module}", *map(shlex.quote, argv or [])])
    print(f"Command: `{command}` ({args.threads} thread(s))\n")
    try:
        print("\n".join(run(args)))
    except UserError as err:
        print(f"Not run: {err}")
    print()
