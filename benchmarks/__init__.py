"""Benchmarks: each `bench_*.py` module has a `main()` that prints a Markdown section; `python -m benchmarks`."""
