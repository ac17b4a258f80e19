"""The place-recognition baselines of Fig. 5: NetVLAD, ResNet50 (Obj-C5), RefineNet (Sem-C5) and the VGG16 they
share."""
