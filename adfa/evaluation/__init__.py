"""Depth evaluation: Eigen/Monodepth2 metrics, per-image median scaling and the published night protocols.

`protocols.PROTOCOLS` names the variants (monodepth2, adfa, adds, rnw); `evaluate.evaluate_depths` runs one
over a split; `report` formats results as the paper's Table 1 (Markdown, CSV, JSON); `tables` scores runs into the
rows of Table 1 / Table 2, `comparison` adds `adfa compare`'s day-twin bound and figures.
"""
