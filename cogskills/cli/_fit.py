"""Command family `_fit`: the main job (filled in by the skills work)."""
from __future__ import annotations

import argparse


def add_commands(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    """Register this family's sub-commands (none yet)."""
