"""Learner config fields that carry their own help text: the experts' `--help` shows it (`trainer.build_parser`)."""

from __future__ import annotations

import dataclasses


def setting(default, help: str):
    """A frozen-dataclass field with `default` whose metadata holds `help`."""
    return dataclasses.field(default=default, metadata=dict(help=help))
