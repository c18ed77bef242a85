"""The ``codesign`` command line: :mod:`codesign.cli.main` builds the parser from one module per
command; each command module imports what it runs only when it runs, so ``codesign plugins``
loads neither MuJoCo nor torch."""
from .main import main

__all__ = ["main"]
