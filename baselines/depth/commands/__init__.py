"""`adfa` subcommands contributed by the baselines, registered as the `adfa.commands` entry points in
pyproject.toml, so that `adfa` lists them without importing `baselines` (dependencies point vpr_night ->
baselines -> adfa)."""
