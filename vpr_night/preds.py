"""`vpr-night query --save-preds N`: one image strip per query, as VPR-methods-evaluation saves its predictions: the
query, then its top N references left to right, each framed green (within `POSITIVE_RADIUS_M`, the field's 25 m),
red (beyond) or grey (unlabelled matches, --no-labels: no frame colour). `preds/index.csv` says which files each
strip shows: `strip, query, ref_1..ref_N, correct_1..correct_N` (the paths relative to preds/, or under
`$VPR_NIGHT_DATA/`; the flags empty for unlabelled matches). `--only-wrong` draws only the queries whose top-1 lies
beyond 25 m."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from vpr_night.recall import POSITIVE_RADIUS_M

PANEL_HEIGHT = 160              # pixels; each panel keeps the query's aspect ratio
BORDER = 6                      # the frame's width in pixels, inside each reference panel
GAP = 10                        # white columns between panels
COLOURS = {True: (0, 200, 0), False: (230, 0, 0), None: (128, 128, 128)}   # RGB: within 25 m, beyond, unlabelled
NO_LABELS_PREDS = 3             # strips' references under --no-labels without --save-preds (VPR-methods-evaluation's
                                # README example: --no_labels --num_preds_to_save 3)


def add_picture_flags(parser) -> None:
    """--save-matches N (the match grid, `vpr_night.plots.match_grid`), --save-preds N and --only-wrong (the
    strips) of `vpr-night query`."""
    from adfa.core.cli import nonnegative_int, positive_int

    parser.add_argument("--save-matches", type=nonnegative_int, default=0, metavar="N",
                        help="draw N queries with their ground truth and each method's top match "
                             "(<workdir>/matches.png, green within 25 m, red beyond)")
    parser.add_argument("--save-preds", type=positive_int, metavar="N",
                        help="write <workdir>/<method>/preds/: one PNG strip per query (the query, then its top N "
                             "references framed green within 25 m, red beyond, grey without labels) and index.csv "
                             f"naming each strip's files (default: none; {NO_LABELS_PREDS} under --no-labels)")
    parser.add_argument("--only-wrong", action="store_true",
                        help="with --save-preds: strips only of the queries whose top-1 lies beyond 25 m")


def preds_count(args) -> int:
    """The references per strip that --save-preds, --only-wrong and --no-labels give (0: no strips), checked with
    --save-matches before anything is described."""
    if args.no_labels and (args.only_wrong or args.save_matches):
        flag = "--only-wrong" if args.only_wrong else "--save-matches"
        raise UserError(f"{flag} needs positions to tell a right match from a wrong one, and --no-labels has none")
    if args.only_wrong and args.save_preds is None:
        raise UserError("--only-wrong goes with --save-preds N")
    return args.save_preds or (NO_LABELS_PREDS if args.no_labels else 0)


def correct_flags(matches, n: int) -> np.ndarray | None:
    """queries x n: whether each of a query's top n lies within 25 m; None for unlabelled matches."""
    from vpr_night.matches import error_matrix

    if not matches.record["labelled"]:
        return None
    return np.nan_to_num(error_matrix(matches.table)[:, :n], nan=np.inf) <= POSITIVE_RADIUS_M


def framed(image: np.ndarray, correct: bool | None) -> np.ndarray:
    """A copy of `image` with a `BORDER`-pixel frame of `correct`'s colour."""
    out = image.copy()
    colour = COLOURS[None if correct is None else bool(correct)]
    out[:BORDER], out[-BORDER:], out[:, :BORDER], out[:, -BORDER:] = colour, colour, colour, colour
    return out


def strip(query: np.ndarray, refs: list[np.ndarray], correct) -> np.ndarray:
    """The query and its framed references side by side, `GAP` white columns apart (all of the query's size)."""
    panels = [query] + [framed(r, c) for r, c in zip(refs, correct, strict=True)]
    h, w = query.shape[:2]
    out = np.full((h, len(panels) * (w + GAP) - GAP, 3), 255, np.uint8)
    for k, panel in enumerate(panels):
        out[:, k * (w + GAP):k * (w + GAP) + w] = panel
    return out


def panel_size(image: np.ndarray) -> tuple[int, int]:
    """(H, W) of the panels of a strip of this query: `PANEL_HEIGHT` tall, the query's aspect ratio."""
    return PANEL_HEIGHT, max(1, round(PANEL_HEIGHT * image.shape[1] / image.shape[0]))


def _name(i: int, image: str | None, stamp: int) -> str:
    """Strip i's file name: its number and the query image's name (its timestamp where the images are unknown)."""
    stem = Path(image).stem if image else str(stamp)
    return f"{i:05d}_{re.sub(r'[^A-Za-z0-9@._-]', '_', stem)}.png"


def _files(source: str | Path, images, stamps, base: Path) -> list[str]:
    """Each frame's image file below `source` as a record in `base` names it (its timestamp where the images are
    unknown)."""
    from adfa.core.paths import portable

    if images is None:
        return [str(int(t)) for t in stamps]
    return [portable(Path(source) / image, base) for image in images]


def save_preds(matches, queries, index, n: int, out: Path, only_wrong: bool = False,
               log: Callable[[str], None] = print) -> int:
    """Strips of each query's top `n` (of `matches`, between `queries`' frames and `index`'s references) in the
    folder `out` (replaced whole), with index.csv; logs and returns how many."""
    import cv2
    import pandas as pd
    from tqdm import tqdm

    from adfa.core.fileio import atomic_folder
    from vpr_night.frames import reference_images

    frames, refs = queries.frames, index.refs
    n = min(n, matches.neighbours.shape[1])
    flags = correct_flags(matches, n)
    if only_wrong and flags is None:
        raise UserError(f"--only-wrong needs positions on both sides, and the index {index.folder} has none "
                        "(built with --no-labels)")
    load_ref = reference_images(index.info["traverse"], refs)
    query_files = _files(frames.source, frames.images, frames.timestamps, out)
    ref_files = _files(index.info["traverse"], refs["image"] if "image" in refs else None, refs["timestamp"], out)
    rows = []
    with atomic_folder(out) as staging:
        for q in tqdm(range(len(frames)), desc=f"strips {matches.record['method']}", unit="query"):
            if only_wrong and flags[q, 0]:
                continue
            query, ranked = frames.load(q, None), matches.neighbours[q, :n]
            size = panel_size(query)
            correct = [None] * n if flags is None else list(flags[q])
            image = strip(cv2.resize(query, size[::-1], interpolation=cv2.INTER_AREA),
                          [load_ref(int(r), size) for r in ranked], correct)
            name = _name(q, frames.images[q] if frames.images else None, int(frames.timestamps[q]))
            ok, png = cv2.imencode(".png", image[:, :, ::-1])
            if not ok:
                raise UserError(f"{out / name}: could not be encoded as PNG")
            (staging / name).write_bytes(png.tobytes())
            rows.append([name, query_files[q], *(ref_files[r] for r in ranked),
                         *("" if c is None else bool(c) for c in correct)])
        columns = ["strip", "query", *(f"ref_{k + 1}" for k in range(n)), *(f"correct_{k + 1}" for k in range(n))]
        pd.DataFrame(rows, columns=columns).to_csv(staging / "index.csv", index=False)
    log(f"{matches.record['method']}: {len(rows)} strips of the top {n} -> {out}")
    return len(rows)
