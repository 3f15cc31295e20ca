"""Subcommands beyond fetch and lod: render, run, report, gate, baseline (registered as they exist)."""
from __future__ import annotations


def register(sub) -> None:
    """Add this module's subcommands to the CLI's subparsers."""
