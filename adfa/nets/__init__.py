"""Networks: ResNet encoders (F_d, F_n, F_p), the depth decoder G_d and the pose decoder G_p."""
