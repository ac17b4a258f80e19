"""A subcommand's flags parsed as its CLI parses them, without running it."""

import argparse


def parse(module, *argv) -> argparse.Namespace:
    """`module.configure`'s parser applied to `argv` (each item turned into text: paths may be passed)."""
    parser = argparse.ArgumentParser()
    module.configure(parser)
    return parser.parse_args([str(a) for a in argv])
