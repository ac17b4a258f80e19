"""Place recognition from Python, one call per step (hloc's way); the `vpr-night` commands parse their flags
and call these.

    from vpr_night import api
    from vpr_night.frames import traverse_frames

    conf = api.method_conf("obj-c5")                      # or any {"extractor": ..., "method": ..., ...}
    refs = api.describe(conf, traverse_frames(day), work / "obj-c5" / "index", domain="day")
    api.build_index(refs)
    index = api.open_index(work / "obj-c5" / "index")
    queries = api.describe(conf, traverse_frames(night), work / "obj-c5" / "query", domain="night", index=index)
    matches = api.search(index, queries)
    matches.save(work / "obj-c5" / "matches.csv")
    api.summarise(matches)["recall_at_25m"]["1"]
    api.search_sequences(index, queries, 10).save(work / "obj-c5+seq10" / "matches.csv")   # SeqSLAM, L = 10

    # --normalize center: each domain centred on its training frames' mean (`vpr_night.centering`)
    day_train = api.describe(conf, traverse_frames(day_train_folder), work / "obj-c5" / "mean-day-train")
    api.build_index(api.center(refs, day_train, work / "obj-c5+center" / "index"))
    index = api.open_index(work / "obj-c5+center" / "index")
    night_train = api.describe(conf, traverse_frames(night_train_folder), work / "obj-c5" / "mean-night-train",
                               domain="night")
    matches = api.search(index, api.center(queries, night_train, work / "obj-c5+center" / "query", index=index))

    # --normalize whiten: centred so, then PCA-whitened to 64 dims fitted on the references (`vpr_night.whitening`)
    api.build_index(api.whiten(refs, day_train, work / "obj-c5+whiten" / "index", dims=64))

`train_baseline(BaselineSettings("obj-c5", out))` trains a baseline's network when no published weights are at
hand. Descriptors, indices and matches are the files `vpr-night index` / `query` write (docs/architecture.md), so
the commands and these calls reuse each other's caches.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vpr_night.baseline_training import BaselineSettings, train_baseline
from vpr_night.extractors import BaseExtractor, Context, load_extractor
from vpr_night.frames import Frames
from vpr_night.index_folder import OpenIndex, open_method_index
from vpr_night.index_spec import IndexParams
from vpr_night.methods import method_conf
from vpr_night.settings import VPRConfig

DEFAULT_SETTINGS = VPRConfig()
DEFAULT_INDEX = IndexParams()

__all__ = ["BaselineSettings", "Context", "Descriptors", "IndexParams", "Matches", "VPRConfig", "build_index",
           "center", "describe", "load_extractor", "method_conf", "open_index", "search", "search_sequences",
           "summarise", "train_baseline", "whiten"]


@dataclasses.dataclass
class Descriptors:
    """The descriptors of `frames` (N x D, float32 or float16) in `folder`, with their descriptors.json."""

    frames: Frames
    array: np.ndarray
    meta: dict[str, Any]
    folder: Path


@dataclasses.dataclass
class Matches:
    """Each query's ranked references: `table` (matches.csv's rows), `record` (matches.json's content),
    `neighbours` and `distances` (queries x k, indices into the index's references)."""

    table: Any
    record: dict[str, Any]
    neighbours: np.ndarray
    distances: np.ndarray
    path: Path | None = None   # where `save` wrote them

    def save(self, path: str | Path) -> Path:
        """matches.csv at `path` and matches.json beside it."""
        from adfa.core.fileio import atomic_path, write_json
        from adfa.core.paths import portable_record

        self.path = Path(path)
        with atomic_path(self.path) as tmp:
            self.table.to_csv(tmp, index=False)
        write_json(self.path.with_suffix(".json"), portable_record(self.record, self.path.parent))
        return self.path


def describe(conf: dict[str, Any] | BaseExtractor, frames: Frames, outdir: str | Path, *, domain: str = "day",
             context: Context | None = None, settings: VPRConfig = DEFAULT_SETTINGS, dtype: str = "float32",
             index: OpenIndex | None = None, log: Callable[[str], None] = print) -> Descriptors:
    """The descriptors of `frames` as images of `domain` ("day" references, "night" queries), cached in
    `outdir`, at the size and batch size of `settings`. `conf` is a method's conf (an extractor is built from it
    with `context`) or a built extractor; with `index`, descriptors that index's references cannot be compared
    with are refused before describing, and the frames' positions are taken to the references' UTM zone
    (`vpr_night.zones`)."""
    from adfa.core.errors import UserError
    from vpr_night.describe import describe_frames, preprocessing
    from vpr_night.index_folder import check_compatible, check_dimensions
    from vpr_night.zones import in_reference_zone

    if context is not None and tuple(context.size) != settings.size:
        raise UserError(f"the context describes at {tuple(context.size)}, the settings at {settings.size}")
    extractor = conf if isinstance(conf, BaseExtractor) else load_extractor(conf, context or Context(
        size=settings.size))
    if index is not None:
        check_compatible(index.info, index.folder, extractor.conf["method"], extractor.fingerprint(),
                         extractor.weights, preprocessing(extractor, domain, settings.size))
        frames = in_reference_zone(frames, index.refs, str(index.folder))
    array, meta = describe_frames(frames, extractor, domain, outdir, settings.size, settings.batch_size, dtype, log)
    if index is not None:
        check_dimensions(index.folder, index.info, meta)
    return Descriptors(frames, array, meta, Path(outdir))


def center(descriptors: Descriptors, mean_of: Descriptors | str | Path | None, outdir: str | Path, *,
           index: OpenIndex | None = None, dtype: str = "float32", log: Callable[[str], None] = print) -> Descriptors:
    """`descriptors` centred on their domain's mean and L2-normalised again (`--normalize center`), cached in
    `outdir` beside mean.npy. `mean_of`: the same method's descriptors of that domain's training frames (day-train
    for references, night-train for queries) or a mean .npy file; None: the queries' own mean (`center-queries`,
    transductive; queries only). With `index`, queries are refused unless its references were centred."""
    from vpr_night.centering import centre, check_index_normalization, resolve_mean
    from vpr_night.index_folder import check_dimensions

    mean, record = resolve_mean(descriptors, mean_of, index)
    if index is not None:
        check_index_normalization(index.info, index.folder, record["mode"])
        check_dimensions(index.folder, index.info, descriptors.meta)
    array, meta = centre(descriptors, mean, record, Path(outdir), dtype, log)
    return Descriptors(descriptors.frames, array, meta, Path(outdir))


def whiten(descriptors: Descriptors, mean_of: Descriptors | str | Path, outdir: str | Path, *,
           dims: int | None = None, index: OpenIndex | None = None, dtype: str = "float32",
           log: Callable[[str], None] = print) -> Descriptors:
    """`--normalize whiten`: `descriptors` centred on their domain's mean (`mean_of`, as `center` takes it), then
    whitened and L2-normalised, cached in `outdir` beside mean.npy (`vpr_night.whitening`). References (no `index`):
    the PCA whitening to `dims` dimensions (default `WHITEN_DIMS`) is fitted on them, centred, and stored as
    whitening.npy; queries: their whitened `index`'s whitening is applied (`dims` not given)."""
    from adfa.core.errors import UserError
    from vpr_night.centering import centre, check_index_normalization, normalization, resolve_mean
    from vpr_night.index_folder import check_dimensions
    from vpr_night.whitening import WHITEN_DIMS, fit_whitening, read_whitening, save_whitening, whiten_record

    if mean_of is None:
        raise UserError("whiten centres each side on its domain's training mean: give the training frames' "
                        "descriptors (or a mean .npy) to centre on")
    mean, record = resolve_mean(descriptors, mean_of, index)
    outdir = Path(outdir)
    if index is None:
        whitening, rows = fit_whitening(descriptors.array, mean, WHITEN_DIMS if dims is None else dims,
                                        str(descriptors.folder))
        source = {"whiten_traverse": Path(descriptors.meta["traverse"]).name, "whiten_frames": rows}
        save_whitening(outdir, whitening)
    else:
        if dims is not None:
            raise UserError("queries are whitened with their index's whitening: leave out its dimensions")
        check_index_normalization(index.info, index.folder, "whiten")
        check_dimensions(index.folder, index.info, descriptors.meta)
        whitening, source = read_whitening(index.folder, index.info), normalization(index.info)
    array, meta = centre(descriptors, mean, whiten_record(record, whitening, source), outdir, dtype, log,
                         project=whitening)
    return Descriptors(descriptors.frames, array, meta, outdir)


def build_index(refs: Descriptors, params: IndexParams = DEFAULT_INDEX, shard_rows: int | None = None) -> dict:
    """A faiss index of the reference descriptors, in their folder (rebuilt only when they or `params`
    changed); returns index.json's content."""
    from vpr_night.index_folder import build_method_index

    return build_method_index(refs.folder, refs.array, refs.meta, params, shard_rows)


def open_index(folder: str | Path, nprobe: int | None = None, ef_search: int | None = None) -> OpenIndex:
    """The index in `folder`, memory-mapped and checked; `nprobe` / `ef_search` for the searches to come."""
    return open_method_index(Path(folder), nprobe, ef_search)


def search(index: OpenIndex | str | Path, queries: Descriptors, top_k: int = VPRConfig.top_k,
           rerank: int | None = None) -> Matches:
    """Each query's `top_k` nearest references (clamped to the index), re-ranked exactly from the top `rerank`
    (default: the index's setting; 0: off). Query positions are compared in the references' UTM zone
    (`vpr_night.zones`)."""
    from vpr_night.faiss_index import search as search_index

    index = _checked(index, queries)
    rerank = index.info["rerank"] if rerank is None else rerank
    distances, neighbours = search_index(index.index, queries.array, top_k, rerank, index.store)
    return _matches(index, queries, neighbours, distances, rerank)


def search_sequences(index: OpenIndex | str | Path, queries: Descriptors, length: int, top_k: int = VPRConfig.top_k,
                     candidates: int | None = None, velocity: tuple[float, float] | None = None,
                     window: int | None = None, rerank: int | None = None) -> Matches:
    """Each query's `top_k` best references by SeqSLAM sequence matching over the `length` query frames ending at
    it (`vpr_night.sequence`): exhaustive, or through each frame's top `candidates` of the index (default:
    exhaustive up to `sequence_search.EXHAUSTIVE_MAX` references, else `CANDIDATES`; 0: exhaustive). `velocity`:
    (v_min, v_max) reference frames per query frame (default: OpenSeqSLAM's 0.8-1.2 times the traverses' ratio of
    GPS steps); `window`: R_window. Named `METHOD+seqL`; the distances are sequence scores."""
    from adfa.core.errors import UserError
    from vpr_night.describe import labelled
    from vpr_night.faiss_index import clamp_k
    from vpr_night.faiss_index import search as search_index
    from vpr_night.sequence import VELOCITY, WINDOW, SequenceParams, sequence_name
    from vpr_night.sequence_search import candidate_count, nominal_velocity
    from vpr_night.sequence_search import search_sequences as search_store

    index = _checked(index, queries)
    rerank = index.info["rerank"] if rerank is None else rerank
    nominal = None
    if velocity is None:
        if not (queries.frames.labelled and labelled(index.refs)):
            raise UserError("sequence matching's default velocity comes from the GPS steps, and these frames have "
                            "no positions (--no-labels); give --sequence-velocity VMIN VMAX")
        nominal = nominal_velocity(queries.frames.positions, index.refs[["northing", "easting"]].to_numpy())
    v_min, v_max = velocity or (VELOCITY[0] * nominal, VELOCITY[1] * nominal)
    params = SequenceParams(length, v_min, v_max, WINDOW if window is None else window).validate()
    n_refs = int(index.index.ntotal)
    top_k = clamp_k(top_k, n_refs)
    count = candidate_count(candidates, n_refs, top_k)
    near = search_index(index.index, queries.array, count, rerank, index.store)[1] if count else None
    distances, neighbours = search_store(index.store, index.refs["timestamp"].to_numpy(), queries.array,
                                         queries.frames.timestamps, params, top_k, near)
    matches = _matches(index, queries, neighbours, distances, rerank)
    matches.record.update(method=sequence_name(matches.record["method"], length), single_image=matches.record["method"],
                          label=f"{matches.record['label']} + SeqSLAM L={length}",
                          sequence={**params.record(), "nominal_velocity": nominal, "candidates": count or "all"})
    return matches


def _checked(index: OpenIndex | str | Path, queries: Descriptors) -> OpenIndex:
    """The index opened, refused for queries normalised otherwise than its references."""
    from vpr_night.centering import check_index_normalization, normalization
    from vpr_night.whitening import check_same_whitening

    index = index if isinstance(index, OpenIndex) else open_index(index)
    check_index_normalization(index.info, index.folder, normalization(queries.meta)["mode"])
    check_same_whitening(index.info, index.folder, normalization(queries.meta))
    return index


def _matches(index: OpenIndex, queries: Descriptors, neighbours: np.ndarray, distances: np.ndarray,
             rerank: int) -> Matches:
    """The `Matches` of ranked `neighbours` of the queries in `index`."""
    from vpr_night.centering import normalization, variant_label, variant_name
    from vpr_night.describe import labelled
    from vpr_night.matches import matches_table
    from vpr_night.zones import in_reference_zone, reference_zone

    frames, refs, info = in_reference_zone(queries.frames, index.refs, str(index.folder)), index.refs, index.info
    ref_positions = refs[["northing", "easting"]].to_numpy() if labelled(refs) else None
    table = matches_table(frames.timestamps, frames.positions, refs["timestamp"].to_numpy(), ref_positions,
                          neighbours, distances, frames.images, refs["image"].to_numpy() if "image" in refs else None)
    normalize, day = normalization(queries.meta), queries.meta["domain"] == "day"
    if normalize["mode"] != "l2":   # the references' mean too
        normalize = {**normalize, "reference_mean_traverse": normalization(info)["mean_traverse"]}
    label = variant_label(info["label"], normalize) + (" (day-image queries)" if day else "")
    record = {"method": variant_name(queries.meta["method"], normalize["mode"], day), "label": label,
              "normalize": normalize, "weights": info["weights"], "index": info["kind"],
              "index_dir": str(Path(index.folder).absolute()), "factory": info["factory"], "rerank": rerank,
              "database_size": int(index.index.ntotal), "top_k": int(neighbours.shape[1]), "queries": len(frames),
              "labelled": frames.labelled and ref_positions is not None,
              "query_traverse": str(Path(frames.source).absolute()), "reference_traverse": info["traverse"],
              "utm_zone": reference_zone(refs) or frames.zone}
    return Matches(table, record, neighbours, distances)


def summarise(matches: Matches | str | Path, max_radius_m: float | None = None,
              bootstrap: int | None = None) -> dict[str, Any]:
    """A method's recall summary, as recall_curve.json holds it per method: recall@1/5/10/20 at 25 m with 95%
    intervals, recall at every radius up to `max_radius_m`, chance recall; from matches or a matches file (named
    by its stem where its matches.json gives no label)."""
    from vpr_night.recall_summary import DEFAULT_MAX_RADIUS_M, MethodRecall
    from vpr_night.significance import BOOTSTRAP_SAMPLES

    radius = DEFAULT_MAX_RADIUS_M if max_radius_m is None else max_radius_m
    samples = BOOTSTRAP_SAMPLES if bootstrap is None else bootstrap
    if isinstance(matches, Matches):
        name = matches.record["method"]
        return MethodRecall(name, matches.table, matches.record, matches.path or Path(name), radius, samples).summary
    path = Path(matches)
    return MethodRecall.read(path.stem, path, radius, samples).summary
