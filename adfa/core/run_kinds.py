"""The `kind` of a run folder (`run.json`, checkpoints) that adfa's trainers write and its predictors read."""

DAY_DEPTH = "day-depth"  # adfa train-day: F_d, G_d (and the Pose-Net)
NIGHT_ENCODER = "night-encoder"  # adfa train-night: F_n for the day run's G_d
MONODEPTH2 = "monodepth2"  # adfa import-monodepth2: a published Monodepth2 model
