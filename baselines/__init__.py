"""The paper's comparison methods: NetVLAD, ResNet50 (Obj-C5), RefineNet (Sem-C5), CycleGAN."""
