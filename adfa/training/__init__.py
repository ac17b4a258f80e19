"""Training plumbing shared by every trainer (train-day, train-night, train-cyclegan, the baselines): the one
adversarial loop, its sources and unpaired batches, running means, the paper's learning-rate schedule,
held-out validation and training-curve PNGs. Run folders themselves are `adfa.core.runs.RunDir`'s."""
