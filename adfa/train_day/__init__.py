"""`adfa train-day`: the day depth model F_d, G_d with the pose network, trained the Monodepth2 way (Sec. 3.1).

step         view synthesis and the photometric + smoothness loss of one batch
sample_order the resumable, rank-sharded order of training samples
state        checkpoint contents: models, optimiser, scheduler, step, RNG states
loop         DayTask, train-day's part of adfa.training's loop, which writes the "day-depth" run folder

One process or torchrun's N (gloo on CPU, NCCL on GPU) is adfa.training.distributed's.

Its settings (`adfa.train_day.config`) and DayDepthModel (`adfa.nets.day_depth`, what DDP wraps) are shared with
inference.
"""
