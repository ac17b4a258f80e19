"""Run every benchmark module (or those named on the command line) and print their Markdown sections."""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys

import benchmarks


def main(argv: list[str]) -> None:
    from adfa.core.host import cpu_name
    from adfa.core.precision import bf16_supported

    names = argv or sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__) if m.name.startswith("bench_"))
    print(f"CPU: {cpu_name()}, {os.cpu_count()} cores; bf16 {'native' if bf16_supported('cpu') else 'not native'}; "
          "each section measures this host's peak in its own run and gives every row's share of it.\n")
    for name in names:
        importlib.import_module(f"benchmarks.{name}").main()


if __name__ == "__main__":
    main(sys.argv[1:])
