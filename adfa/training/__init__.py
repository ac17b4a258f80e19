"""Training shared by every trainer (train-day, train-night, train-cyclegan, the baselines): the one training loop
(`loop`) and its stopping and selection rule (`stopping`), the adversarial trainers' task (`game`), one process or
torchrun's N (`distributed`), sources and unpaired batches, running means, the paper's learning-rate schedule,
held-out validation and training-curve PNGs. Run folders themselves are `adfa.core.runs.RunDir`'s."""
