"""Published numbers on Oxford RobotCar night (other data than ours: for orientation beside our tables).

ADFA paper (Vankadari et al., ECCV 2020), Table 1 (498 night test frames of 2014-12-16-18-44-24) and
Table 2 (stage ablation, 40 m). Values as printed in the paper.
"""

from adfa.evaluation.metrics import METRIC_NAMES

_TABLE1 = {
    "60": {
        "Monodepth2 (Day)": (0.7221, 11.5155, 14.253, 0.663, 0.252, 0.467, 0.644),
        "Monodepth2 (Night)": (0.3990, 38.8965, 23.596, 0.408, 0.482, 0.760, 0.894),
        "CycleGAN": (0.7587, 12.7944, 13.681, 0.663, 0.277, 0.503, 0.688),
        "ADFA (with KITTI)": (0.3589, 5.1174, 11.611, 0.384, 0.424, 0.730, 0.914),
        "ADFA (with Oxford)": (0.2327, 3.783, 10.089, 0.319, 0.668, 0.844, 0.924),
    },
    "40": {
        "Monodepth2 (Day)": (0.6108, 6.9513, 9.945, 0.592, 0.267, 0.502, 0.695),
        "Monodepth2 (Night)": (0.2921, 7.5395, 10.686, 0.332, 0.588, 0.829, 0.932),
        "CycleGAN": (0.6497, 7.9346, 9.521, 0.596, 0.298, 0.546, 0.740),
        "ADFA (with KITTI)": (0.2984, 3.2349, 7.801, 0.328, 0.495, 0.833, 0.942),
        "ADFA (with Oxford)": (0.2005, 2.5750, 7.172, 0.278, 0.735, 0.883, 0.942),
    },
}

ADFA_TABLE1 = {cap: {name: dict(zip(METRIC_NAMES, values, strict=True)) for name, values in rows.items()}
               for cap, rows in _TABLE1.items()}

ADFA_TABLE2_40M = {
    "all stages": {"abs_rel": 0.2071, "sq_rel": 2.8971, "rmse": 7.619, "rmse_log": 0.282},
    "without cnv-1": {"abs_rel": 0.2038, "sq_rel": 2.7908, "rmse": 7.461, "rmse_log": 0.280},
    "without cnv-1,2": {"abs_rel": 0.2005, "sq_rel": 2.575, "rmse": 7.172, "rmse_log": 0.278},
    "without cnv-1,2,3": {"abs_rel": 0.2260, "sq_rel": 2.574, "rmse": 7.283, "rmse_log": 0.300},
}
