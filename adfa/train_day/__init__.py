"""`adfa train-day`: the day depth model F_d, G_d with the pose network, trained the Monodepth2 way (Sec. 3.1).

step         view synthesis and the photometric + smoothness loss of one batch
sampling     the resumable, rank-sharded order of training samples
distributed  torchrun / single-process set-up (gloo on CPU, NCCL on GPU), rank-aware reductions
state        checkpoint contents: models, optimiser, scheduler, step, RNG states
loop         the training loop writing a "day-depth" run folder

Its settings (`adfa.train_day.config`) and DayDepthModel (`adfa.nets.day_depth`, what DDP wraps) are shared with
inference.
"""
