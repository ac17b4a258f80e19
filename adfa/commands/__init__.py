"""Subcommands of `adfa`: one module per command, found by name (make_town.py -> `adfa make-town`)."""
