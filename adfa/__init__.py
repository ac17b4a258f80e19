"""ADFA: night-time monocular depth by adversarial domain feature adaptation (Vankadari et al., ECCV 2020)."""

__version__ = "0.1.0"
