"""Command family `_report` (filled in by its issue)."""
from __future__ import annotations

import argparse


def add_commands(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Register this family's sub-commands (none yet)."""
