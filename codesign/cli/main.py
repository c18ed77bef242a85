"""Parser and error handling of the ``codesign`` command.  Every error reaches the user as one line
and a non-zero exit: 2 for bad input (unknown plugin, malformed file, out-of-bounds design), 1 for
anything unexpected (run with CODESIGN_DEBUG=1 to see the traceback), 130 on Ctrl-C."""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import CodesignError
from . import compare, fit_human, plugins, report, run, simulate, synergies, train, validate

#: one module per command, in the order ``codesign --help`` lists them
COMMANDS = (plugins, simulate, validate, run, compare, fit_human, report, train, synergies)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="codesign", description="Human-in-the-loop co-design of interactive "
                                "robots on a simulated musculoskeletal human.")
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def _glue_negative_values(argv: list[str]) -> list[str]:
    """"--forces -200,-150" would look like an option to argparse: glue the value on."""
    out = list(argv)
    for i in range(len(out) - 1):
        if out[i] == "--forces" and out[i + 1][:1] == "-" and out[i + 1][1:2].isdigit():
            out[i:i + 2] = [f"--forces={out[i + 1]}", ""]
    return [a for a in out if a != ""]


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()          # loads the plugins (their options): may fail on a bad plugin
        args = parser.parse_args(_glue_negative_values(argv))
        return int(args.func(args) or 0)
    except CodesignError as exc:
        print(f"codesign: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("codesign: interrupted (results written so far are kept)", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns surprises into one line
        if os.environ.get("CODESIGN_DEBUG"):
            raise
        print(f"codesign: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              "(set CODESIGN_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
