"""The faiss factory strings an index can be built from, checked before anything is described or built.

A string is `[PCA[W][R]<k>,] [transforms,] [IVF<n>[_HNSW<m>],] encoding`, comma-separated:
- transforms: `OPQ<m>[_<d>]` (an OPQ rotation for m sub-quantisers, to d dimensions), `RR<d>` (a random
  rotation), `L2norm`; a PCA stage comes first only (`vpr_night.faiss_index.fit_pca` learns it);
- inverted lists: `IVF<n>` (`{nlist}` for 4 sqrt(N)), their centroids found through an HNSW graph of m links
  per node with `_HNSW<m>`;
- the encoding, last: `Flat`, `PQ<m>[x<bits>]` (m sub-quantisers of 1 to 16 bits) or `SQ4|SQ6|SQ8|SQfp16|SQbf16`.
Every number is a positive integer (HNSW's at least 2); sizes the data cannot support are lowered later, with a
warning (`vpr_night.index_spec.resolve`). Anything else is refused naming the part (faiss aborts the whole
process on some, e.g. `IVF4_HNSW0`).
"""

from __future__ import annotations

import re
from typing import NamedTuple

from adfa.core.errors import UserError

_NUMBER = r"(-?\d+)"
FORMS = {   # name -> (regex of one part, the names of its numbers)
    "PCA": (re.compile(rf"PCA(W?)(R?){_NUMBER}$"), ("", "", "PCA components")),
    "OPQ": (re.compile(rf"OPQ{_NUMBER}(?:_{_NUMBER})?$"), ("OPQ sub-quantisers", "OPQ output dimensions")),
    "RR": (re.compile(rf"RR{_NUMBER}$"), ("random rotation dimensions",)),
    "L2norm": (re.compile(r"L2norm$"), ()),
    "IVF": (re.compile(rf"IVF({_NUMBER[1:-1]}|\{{nlist\}})(?:_HNSW{_NUMBER}?)?$"), ("IVF lists", "HNSW links")),
    "PQ": (re.compile(rf"PQ{_NUMBER}(?:x{_NUMBER})?(?:np)?$"), ("PQ sub-quantisers", "PQ bits")),
    "SQ": (re.compile(r"SQ(4|6|8|fp16|bf16)$"), ("",)),
    "Flat": (re.compile(r"Flat$"), ()),
}
TRANSFORMS, ENCODINGS = ("PCA", "OPQ", "RR", "L2norm"), ("Flat", "PQ", "SQ")
LOWEST = {"HNSW links": 2}        # an HNSW graph of one link per node crashes faiss
HIGHEST = {"PQ bits": 16}
SYNTAX = ("PCA[W][R]<k>, OPQ<m>[_<d>], RR<d>, L2norm, IVF<n>[_HNSW<m>], then Flat, PQ<m>[x<bits>] or "
          "SQ4|SQ6|SQ8|SQfp16|SQbf16")


class Part(NamedTuple):
    """One component of a factory string: its form (a key of FORMS), its text and its regex match."""

    form: str
    text: str
    match: re.Match


def _check_number(kind: str, text: str, what: str, value: int) -> None:
    low, high = LOWEST.get(what, 1), HIGHEST.get(what)
    if value < low or (high is not None and value > high):
        bound = f"from {low} to {high}" if high else f"at least {low}"
        raise UserError(f"--index {kind!r}: in {text!r}, the {what} must be {bound}, not {value}")


def _part(kind: str, text: str, presets: str) -> Part:
    for form, (regex, numbers) in FORMS.items():
        if match := regex.match(text):
            for what, value in zip(numbers, match.groups(), strict=True):
                if what and value not in (None, "{nlist}"):
                    _check_number(kind, text, what, int(value))
            return Part(form, text, match)
    if re.match(r"(IVF\d+_)?HNSW\d*$|IDMap|Refine", text):
        raise UserError(f"--index {kind!r}: {text!r} cannot be built in shards (only flat-code and IVF indices "
                        "can be built in shards); for a graph, use IVF<n>_HNSW<m>")
    if text == kind:
        raise UserError(f"--index {kind!r}: not a preset ({presets}) nor a faiss factory string of the components "
                        f"vpr-night builds ({SYNTAX})")
    raise UserError(f"--index {kind!r}: {text!r} is not a component vpr-night builds ({SYNTAX})")


def parse_factory(kind: str, factory: str, presets: str) -> list[Part]:
    """The parts of `factory` (what `kind`, named in messages, stands for), checked in form and order; `presets`
    names the presets in messages."""
    texts = [p.strip() for p in factory.split(",")]
    if not factory.strip() or not all(texts):
        raise UserError(f"--index {kind!r}: not a preset ({presets}) nor a faiss factory string (an empty part)")
    parts = [_part(kind, text, presets) for text in texts]
    seen_ivf = None
    for i, part in enumerate(parts):
        where = f"--index {kind!r}: {part.text!r}"
        if part.form == "PCA" and i:
            raise UserError(f"{where}: a PCA stage comes first only")
        if part.form in TRANSFORMS and seen_ivf:
            raise UserError(f"{where} comes after {seen_ivf!r}: transforms go before the inverted lists")
        if part.form == "IVF":
            if seen_ivf:
                raise UserError(f"{where}: a second inverted-list stage after {seen_ivf!r}")
            seen_ivf = part.text
        if part.form in ENCODINGS and i + 1 < len(parts):
            raise UserError(f"{where} is the encoding and comes last, but {parts[i + 1].text!r} follows it")
    if parts[-1].form not in ENCODINGS:
        if [p.form for p in parts] == ["PCA"]:
            raise UserError(f"--index {kind!r}: nothing after the PCA stage (add e.g. ',Flat')")
        raise UserError(f"--index {kind!r}: {parts[-1].text!r} needs an encoding after it (Flat, PQ<m> or "
                        f"SQ8, e.g. '{factory.strip()},PQ16')")
    return parts
