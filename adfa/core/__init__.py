"""Shared plumbing of both CLIs: errors, command-line helpers, settings, atomic files, locks, paths, run
folders, precision and threads."""
