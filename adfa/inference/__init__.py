"""Depth inference from run folders; imports no training module (adfa.train_day, adfa.train_night, adfa.training).

predictor        load_predictor(run_dir, device): the run kind's loader, an `adfa.predictors` entry point
depth_predictor  DepthPredictor: depth from images through an encoder and G_d
night_encoder    F_n of a "night-encoder" run
monodepth2       `adfa import-monodepth2` and the predictor of the "monodepth2" run it writes
"""
