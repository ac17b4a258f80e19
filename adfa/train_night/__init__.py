"""`adfa train-night`: learn the night encoder F_n against multi-stage PatchGAN discriminators (paper Sec. 3.2),
and the depth tables that compare it with the baselines (Sec. 4.3).

config      NightConfig and its profiles
networks    F_n as a copy of the frozen F_d, the D_i of the adapted stages, stage parsing and checks
step        one adversarial update of the D_i and of F_n (equations (2)-(3))
monitor     running means of the losses and accuracies; discriminator-collapse detection
schedule    Adam's learning rate halved at 3/5 and 4/5 of the steps (paper Sec. 4.2)
batches     endless shuffled batches of unpaired images
sources     the day run and the unpaired day/night image sets at its input size (also train-cyclegan)
checkpoints the recorded config, newest-checkpoint-only saving, resume point, logged steps (also train-cyclegan)
curves      the training-curve PNG
loop        the resumable training loop writing a "night-encoder" run folder
predictor   night depth G_d(F_n(I_n)) from a "night-encoder" run
tables      runs -> night-test rows of Table 1 / Table 2 in Markdown, CSV and JSON
comparison  the issue's targets (the paper's ordering) and the Fig. 4 / failure-case figures of `adfa compare`
"""
