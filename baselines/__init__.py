"""The paper's comparison methods: the depth baseline (`depth/`: CycleGAN) and the place-recognition baselines
(`vpr/`: NetVLAD, ResNet50 (Obj-C5), RefineNet (Sem-C5))."""
