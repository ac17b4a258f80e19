"""Training plumbing shared by every trainer (train-day, train-night, train-cyclegan): the paper's
learning-rate schedule, unpaired batches, run-folder checkpoints and training-curve PNGs."""
