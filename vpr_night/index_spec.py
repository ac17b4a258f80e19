"""Which index to build: a named preset or a faiss factory string, clamped to the database it indexes.

Presets (d = descriptor dimension, N = references; bytes per reference as the index holds them):
- exact / flat  `Flat`: IndexFlatL2, exact (the convention of every VPR toolkit), 4 d bytes.
- pca-flat      `PCA256,Flat`: 1 KiB.
- compact       `PCA256,PQ64`: 64-byte codes scanned exhaustively, 64 B.
- ivfpq         `IVF{nlist},PQ64`: 64-byte codes + an 8-byte id in inverted lists, 72 B.
- city          `PCA224,OPQ56,IVF{nlist}_HNSW32,PQ56`: OPQ-rotated 56-byte codes + id (64 B) in lists found through
                an HNSW graph over the centroids; re-ranks its top 100 exactly by default.
Any other `--index` is a faiss factory string of the parts `vpr_night.factory_parse` accepts, checked when the
`IndexParams` is made (e.g. `OPQ64,IVF4096_HNSW32,PQ64`). `{nlist}` stands for 4 sqrt(N). A leading `PCA<k>` /
`PCAW<k>` (whitened) / `PCAR<k>` (rotated) stage is learnt by `fit_pca`.

Training is bounded: the PCA sees at most `max_train` references, 16 per component and 1 GiB of them; the later
stages at most `max_train` PCA-reduced ones (1 GiB). Numbers the data cannot support are lowered, with a warning: PCA
components to the dimension and the training size, OPQ and random-rotation output dimensions to their input's,
IVF lists to 1 per 39 training vectors (faiss's minimum), OPQ and PQ sub-quantisers to a divisor of the
dimension, PQ bits (and the codes OPQ trains for) to log2 of the training size; a stage too few references can
train (OPQ: fewer than its input dimension; PQ: one) is refused. PQ stages skip faiss's polysemous training (`np`):
it takes minutes and only serves Hamming-filtered search, which is not used here.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

from adfa.core.errors import UserError
from vpr_night.factory_parse import Part, parse_factory

PRESETS: dict[str, tuple[str, int]] = {   # name -> (factory string, default re-ranking depth)
    "exact": ("Flat", 0),
    "flat": ("Flat", 0),
    "pca-flat": ("PCA256,Flat", 0),
    "compact": ("PCA256,PQ64", 0),
    "ivfpq": ("IVF{nlist},PQ64", 0),
    "city": ("PCA224,OPQ56,IVF{nlist}_HNSW32,PQ56", 100),
}
TRAIN_BYTES = 1 << 30
PCA_SAMPLES_PER_COMPONENT = 16   # enough for the leading components; the eigensolver is cubic in the sample


@dataclasses.dataclass(frozen=True)
class IndexParams:
    kind: str = "flat"        # a preset name or a faiss factory string
    max_train: int = 160_000  # training references per stage (and at most 1 GiB of them): 4 sqrt(1e6) lists x 39
    nprobe: int = 32          # IVF lists searched, stored in the index (a query may change it)
    ef_search: int = 64       # HNSW search depth, likewise

    def __post_init__(self):
        """Refuse what cannot be built before anything is described or built."""
        for flag, value in (("--max-train", self.max_train), ("--nprobe", self.nprobe),
                            ("--ef-search", self.ef_search)):
            if not isinstance(value, int) or value < 1:
                raise UserError(f"{flag} must be a positive integer, got {value!r}")
        _parts(self.kind)


@dataclasses.dataclass(frozen=True)
class Resolved:
    """The index an `IndexParams` becomes for `n` references of dimension `dim`."""
    kind: str            # the preset name, or the factory string as given
    factory: str         # the factory string after the PCA stage, numbers clamped to the data
    dim: int
    pca_dim: int = 0     # 0: no PCA stage
    whiten: bool = False
    rotate: bool = False
    n_train_pca: int = 0
    n_train: int = 0     # training vectors for the stages after the PCA
    pq_bits: int = 8     # bits per code of the (last) product quantiser
    rerank: int = 0

    @property
    def ivf(self) -> bool:
        return "IVF" in self.factory

    @property
    def factory_full(self) -> str:
        pca = f"PCA{'W' * self.whiten}{'R' * self.rotate}{self.pca_dim}," if self.pca_dim else ""
        return pca + self.factory


def _parts(kind: str) -> list[Part]:
    """The checked parts of a preset's or a factory string's factory string."""
    return parse_factory(kind, PRESETS.get(kind, (kind, 0))[0], ", ".join(PRESETS))


def _train_rows(n: int, max_train: int, dim: int) -> int:
    return max(1, min(n, max_train, TRAIN_BYTES // (4 * dim)))


def _largest_divisor_at_most(n: int, limit: int) -> int:
    return max(m for m in range(1, min(n, limit) + 1) if n % m == 0)


def _lowered(what: str, got: int, wanted: int, why: str) -> int:
    if got < wanted:
        warnings.warn(f"{what}: {got} instead of {wanted} ({why})", stacklevel=4)
    return got


def _check_trainable(kind: str, form: str, text: str, n_train: int, dim: int) -> None:
    """Refuse a stage that `n_train` training vectors of dimension `dim` cannot train (faiss's OPQ corrupts
    memory when trained on fewer vectors than dimensions)."""
    least = {"OPQ": max(2, dim), "PQ": 2}.get(form, 1)
    if n_train < least:
        raise UserError(f"--index {kind!r}: {text!r} needs at least {least} training descriptors"
                        f"{' (its input dimension)' if least == dim else ''}, there are {n_train}"
                        f"{'; reduce the dimension first, e.g. with a PCA stage' if least == dim else ''}")


def resolve(params: IndexParams, n: int, dim: int) -> Resolved:
    """Clamp the preset or factory string of `params` to `n` references of dimension `dim`."""
    rerank = PRESETS.get(params.kind, (params.kind, 0))[1]
    parts = _parts(params.kind)
    pca = dict(pca_dim=0, whiten=False, rotate=False, n_train_pca=0)
    cur = dim
    if parts[0].form == "PCA":
        match = parts.pop(0).match
        wanted = int(match[3])
        n_pca = _train_rows(n, min(params.max_train, PCA_SAMPLES_PER_COMPONENT * wanted), dim)
        cur = _lowered("PCA components", min(wanted, dim, n_pca), wanted,
                       f"{n_pca} training descriptors of dimension {dim}")
        pca = dict(pca_dim=cur, whiten=bool(match[1]), rotate=bool(match[2]), n_train_pca=n_pca)
    n_train = _train_rows(n, params.max_train, cur)
    out, pq_bits = [], max(1, min(8, int(math.log2(n_train))))   # the codes OPQ trains for, unless a PQ says
    for form, text, match in parts:
        _check_trainable(params.kind, form, text, n_train, cur)
        if form == "OPQ":
            d_out = _lowered("OPQ output dimensions", min(int(match[2] or cur), cur), int(match[2] or cur),
                             f"the input has {cur}")
            m = _lowered("OPQ sub-quantisers", _largest_divisor_at_most(d_out, int(match[1])), int(match[1]),
                         f"a divisor of dimension {d_out}")
            text, cur = f"OPQ{m}_{d_out}", d_out
        elif form == "RR":
            cur = _lowered("random rotation dimensions", min(int(match[1]), cur), int(match[1]),
                           f"the input has {cur}")
            text = f"RR{cur}"
        elif form == "PQ":
            m = _lowered("PQ sub-quantisers", _largest_divisor_at_most(cur, int(match[1])), int(match[1]),
                         f"a divisor of dimension {cur}")
            wanted_bits = int(match[2] or 8)
            pq_bits = _lowered("PQ bits", min(wanted_bits, max(1, int(math.log2(n_train)))), wanted_bits,
                               f"{n_train} training descriptors")
            text = f"PQ{m}x{pq_bits}np"   # np: no polysemous training (minutes; never searched)
        elif form == "IVF":
            wanted = round(4 * math.sqrt(n)) if match[1] == "{nlist}" else int(match[1])
            nlist = _lowered("IVF lists", max(1, min(wanted, n_train // 39)), wanted,
                             f"faiss needs 39 training descriptors per list, there are {n_train}")
            text = f"IVF{nlist}" + (f"_HNSW{match[2] or ''}" if "_HNSW" in text else "")
        out.append(text)
    return Resolved(params.kind, ",".join(out), dim, **pca, n_train=n_train, pq_bits=pq_bits,
                    rerank=rerank)
