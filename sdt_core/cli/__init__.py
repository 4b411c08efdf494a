"""The ``sdt`` command line (``main``) and the commands that orchestrate several layers: ``bench`` and ``demo``."""

from .commands import main

__all__ = ["main"]
