"""The one error type the command line reports as a single line (exit code 2)."""


class CodesignError(Exception):
    """Bad input, an unknown plugin, a diverged simulation: anything the user can act on."""
