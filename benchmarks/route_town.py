"""A generated route town's descriptors, for the city-scale benchmarks (`bench_sequence`, `bench_index`) on a
checkout where no night town has been described yet.

One route of `--refs` reference places 2 m apart, with descriptors that change smoothly along it: an AR(1)
process of correlation `--rho` per frame, isotropic, of unit variance per dimension. The queries are the
references of `--queries` consecutive places from the 50th on, plus Gaussian noise of `--noise` per dimension
(the night's appearance change), at the same positions and in route order, so that sequence matching can follow
them. `--distractor-routes` independent routes of as many frames stand for other towns. With the defaults
(4096-d, rho 0.9, noise 28) single-image R@1 at 25 m against 1e4 references is about where ours-c5's is on the
reference town.

    python -m benchmarks.route_town --out DIR [--dim 4096] [--refs 1100] [--queries 500] [--rho 0.9]
        [--noise 28] [--distractor-routes 8] [--method ours-c5] [--seed 0]

writes `DIR/town/<method>/{index,query}` and `DIR/other/route-K/<method>/index` (descriptors.npy, descriptors.json,
frames.csv), the layout `benchmarks.city_data` reads: `--workdir DIR/town --distractors DIR/other`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path

SPACING_M = 2.0
FIRST_QUERY = 50
# the generator's own random stream: default_rng(seed) is default_rng([seed, 0]), the stream of the first block
# of perturbed copies that benchmarks.city_data adds, which would then carry the queries' noise and match them
ROUTE_STREAM = 0x726F757465


def route_descriptors(rng: np.random.Generator, frames: int, dim: int, rho: float) -> np.ndarray:
    """(frames, dim) float32: x_0 ~ N(0, I), x_t = rho x_{t-1} + sqrt(1 - rho^2) e_t, e_t ~ N(0, I)."""
    out = np.empty((frames, dim), np.float32)
    out[0] = rng.standard_normal(dim, dtype=np.float32)
    keep, fresh = np.float32(rho), np.float32(np.sqrt(1 - rho * rho))
    for t in range(1, frames):
        out[t] = keep * out[t - 1] + fresh * rng.standard_normal(dim, dtype=np.float32)
    return out


def write_traverse(folder: Path, descriptors: np.ndarray, positions: np.ndarray, method: str,
                   model: str = "route-town", settings: dict | None = None) -> None:
    """`folder` as `vpr-night index` or `query` leaves it: the descriptors' store and frames.csv. `model` and
    `settings` (what generated them) are the store's key, which a town's distractors must share and which makes a
    folder generated with other settings be rewritten, not reused."""
    import pandas as pd

    from vpr_night.store import compute_cached

    parts = {"model": model, "images": folder.as_posix(), "preprocessing": {"generated": settings or {}}}
    compute_cached(folder, parts, len(descriptors), lambda start: iter([descriptors[start:]]), {"method": method},
                   log=lambda _: None)
    with atomic_path(folder / "frames.csv") as tmp:
        pd.DataFrame({"northing": positions[:, 0], "easting": positions[:, 1]}).to_csv(tmp, index=False)


def write_route_town(out: Path, dim: int = 4096, refs: int = 1100, queries: int = 500, rho: float = 0.9,
                     noise: float = 28.0, distractor_routes: int = 8, method: str = "ours-c5",
                     seed: int = 0) -> None:
    """The town and its distractor routes under `out` (see the module's docstring)."""
    if not 0 <= rho < 1:
        raise UserError(f"--rho {rho}: the correlation per frame must lie in [0, 1)")
    if queries < 1 or FIRST_QUERY + queries > refs:
        raise UserError(f"--queries {queries}: the queries are references {FIRST_QUERY}.. of the {refs}; "
                        f"choose 1 to {refs - FIRST_QUERY}")
    settings = {"dim": dim, "refs": refs, "queries": queries, "rho": rho, "noise": noise,
                "distractor_routes": distractor_routes, "seed": seed}
    rng = np.random.default_rng([seed, ROUTE_STREAM])
    route = route_descriptors(rng, refs, dim, rho)
    positions = np.stack([SPACING_M * np.arange(refs), np.zeros(refs)], axis=1)
    places = slice(FIRST_QUERY, FIRST_QUERY + queries)
    night = route[places] + np.float32(noise) * rng.standard_normal((queries, dim), dtype=np.float32)
    write_traverse(out / "town" / method / "index", route, positions, method, settings=settings)
    write_traverse(out / "town" / method / "query", night, positions[places], method, settings=settings)
    for k in range(distractor_routes):
        other = route_descriptors(rng, refs, dim, rho)
        write_traverse(out / "other" / f"route-{k}" / method / "index", other, positions + 1e5 * (k + 1), method,
                       settings=settings)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.route_town", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--dim", type=int, default=4096)
    parser.add_argument("--refs", type=int, default=1100)
    parser.add_argument("--queries", type=int, default=500)
    parser.add_argument("--rho", type=float, default=0.9)
    parser.add_argument("--noise", type=float, default=28.0)
    parser.add_argument("--distractor-routes", type=int, default=8)
    parser.add_argument("--method", default="ours-c5")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    write_route_town(args.out, args.dim, args.refs, args.queries, args.rho, args.noise, args.distractor_routes,
                     args.method, args.seed)
    print(f"route town -> {args.out}: --workdir {args.out / 'town'} --distractors {args.out / 'other'} "
          f"--method {args.method}")


if __name__ == "__main__":
    main(sys.argv[1:])
