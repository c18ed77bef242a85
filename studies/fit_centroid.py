"""A ``codesign fit-human`` run's centroid as a parameter file: the mean design of one full CMA
generation (default the last), merged with the parameters the run held fixed, with the run's
provenance. A run still going can be read (its own params.json is left alone); with
``--fresh-starts`` the centroid, not the best row (the luckiest draw on one generation's starts),
is what a validation should grade.

    python studies/fit_centroid.py RUN --out FILE [--generation G]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reflexkit import run_main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", help="a fit-human run directory")
    ap.add_argument("--out", required=True, help="the parameter file to write")
    ap.add_argument("--generation", type=int, default=None, help="a full generation (default: the last)")
    a = ap.parse_args(argv)

    def body():
        from codesign.cli.fit_human import write_parameters
        from codesign.errors import CodesignError
        from codesign.optimize.store import read_config
        run = Path(a.run)
        if not (run / "run.json").is_file():
            raise CodesignError(f"{run}: not a fit-human run (no run.json)")
        path, = write_parameters(run, read_config(run), a.out, "centroid", a.generation, own=False)
        print(f"wrote {path}")
    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
