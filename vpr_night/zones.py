"""The UTM zone of place recognition's positions, and the rule when queries and references differ in it.

Every set of frames records the zone its positions are in (`Frames.zone`, "30U"; a traverse's `utm_zone`
column, a VPR folder's names, an image folder's first image), and every frames.csv writes it beside each
position. Queries in another zone than the index's references are converted to the references' zone through
WGS84 (`adfa.geometry.utm.convert_zone`), with a warning naming both zones, so that distances are planar in one zone.
Where one side's zone is unknown (a VPR folder whose names leave it empty, an index of before the zone was
recorded), the positions are compared as they are, with a warning saying so.
"""

from __future__ import annotations

import dataclasses
import warnings

from adfa.geometry.utm import convert_zone, zone_label


def reference_zone(refs) -> str | None:
    """The zone of an index's references: frames.csv's `zone` column (None where it has none)."""
    if "zone" not in refs or not len(refs):
        return None
    return str(refs["zone"].iloc[0])


def in_reference_zone(frames, refs, where: str):
    """`frames` (the queries) with positions in the zone of `refs` (the references of the index in `where`)."""
    from vpr_night.describe import labelled

    target = reference_zone(refs)
    if target == frames.zone or not (frames.labelled and labelled(refs)):   # --no-labels: no positions to compare
        return frames
    if target is None or frames.zone is None:
        known = f"the queries' is {frames.zone}" if target is None else f"the references' ({where}) is {target}"
        warnings.warn(f"UTM zone unknown on one side ({known}); positions compared as if in one zone",
                      stacklevel=2)
        return frames
    target = zone_label(target, f"{where}/frames.csv")
    warnings.warn(f"queries {frames.source} lie in UTM zone {frames.zone}, the references ({where}) in {target}: "
                  f"query positions converted to zone {target}", stacklevel=2)
    return dataclasses.replace(frames, positions=convert_zone(frames.positions, frames.zone, target), zone=target)
