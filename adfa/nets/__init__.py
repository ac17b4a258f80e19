"""Networks: ResNet encoders (F_d, F_n, F_p), the depth decoder G_d, the pose decoder G_p, the PatchGAN
discriminators and DayDepthModel (F_d, G_d and the Pose-Net in one module)."""
