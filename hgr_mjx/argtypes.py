"""argparse types the entry points share, so that a bad count is refused with a message that names it
(no JAX import: `--help` stays fast)."""

from __future__ import annotations

import argparse


def positive_int(text: str) -> int:
    """An integer above 0: '--steps -5' says 'must be a positive integer, got -5'."""
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be a positive integer, got {value}')
    return value


def non_negative_int(text: str) -> int:
    """An integer of at least 0."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be 0 or a positive integer, got {value}')
    return value
