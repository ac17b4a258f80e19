"""The losses: photometric (Monodepth2's, Eq. 1-3 of the paper) and adversarial (Eq. 4-6)."""
