"""`adfa train-night`: learn the night encoder F_n against multi-stage PatchGAN discriminators (paper Sec. 3.2),
and the depth tables that compare it with the baselines (Sec. 4.3).

config      NightConfig and its profiles
networks    F_n as a copy of the frozen F_d, the D_i of the adapted stages, stage parsing and checks
step        one adversarial update of the D_i and of F_n (equations (2)-(3))
monitor     running means of the losses and accuracies; discriminator-collapse detection
sources     the day run and the unpaired day/night image sets at its input size (also train-cyclegan)
loop        the resumable training loop writing a "night-encoder" run folder
predictor   night depth G_d(F_n(I_n)) from a "night-encoder" run
tables      runs -> night-test rows of Table 1 / Table 2 in Markdown, CSV and JSON
comparison  the day twin's bound and the Fig. 4 / failure-case figures of `adfa compare`

The learning-rate schedule, unpaired batches, checkpoints and curves are shared with the other trainers
in adfa.training.
"""
