"""The `kind` of a run folder (`run.json`, checkpoints) that adfa's trainers write and its predictors read, and of
the place-recognition head on F_d, which `baselines` trains and `vpr_night` checks against the F_d it describes with."""

DAY_DEPTH = "day-depth"  # adfa train-day: F_d, G_d (and the Pose-Net)
NIGHT_ENCODER = "night-encoder"  # adfa train-night: F_n for the day run's G_d
MONODEPTH2 = "monodepth2"  # adfa import-monodepth2: a published Monodepth2 model
VPR_HEAD = "vpr-head"  # vpr-night train-baseline --method ours-vlad|ours-gem: a pooling head on F_d's conv5
