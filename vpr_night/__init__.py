"""Day-night visual place recognition with encoder features (the ADFA paper's second study)."""

__version__ = "0.1.0"
