"""The depth baseline of Table 1: CycleGAN night-to-day translation, then the day model (an `adfa
train-cyclegan` plugin command and an `adfa.predictors` loader)."""
