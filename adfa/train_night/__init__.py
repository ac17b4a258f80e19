"""`adfa train-night`: learn the night encoder F_n against multi-stage PatchGAN discriminators (paper Sec. 3.2).

config      NightConfig and its profiles
networks    F_n as a copy of the frozen F_d, the D_i of the adapted stages, stage parsing and checks
step        one adversarial update of the D_i and of F_n (equations (2)-(3))
paired      the paired-feature reference's update on a night traverse and its day twin
monitor     discriminator-collapse detection
loop        NightTask, the "night-encoder" run's game (networks, rates, curves) handed to adfa.training's loop

The training loop and its adversarial task (GameTask), the sources (day run, unpaired image sets), the
learning-rate schedule, unpaired batches, running means and curves are shared with the other trainers in
adfa.training; night depth G_d(F_n(I_n)) is read by adfa.inference, and the depth tables (Sec. 4.3) are
adfa.evaluation's.
"""
