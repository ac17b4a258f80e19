"""Subcommands of `vpr-night`: one module per command, found by name (recall_curve.py -> `recall-curve`)."""
