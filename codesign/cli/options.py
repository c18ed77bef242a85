"""Options shared by the commands: the setup (which human, device, task, controllers), plugin
options (hooks ``codesign_addoption`` / ``codesign_configure_spec``), execution (workers, Dask)
and JSON option objects."""
from __future__ import annotations

import argparse
import json

from .. import registry
from ..errors import CodesignError
from ..sim.spec import SetupSpec


def json_object(text, flag: str) -> dict:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise CodesignError(f"{flag}: not valid JSON ({e.msg} at character {e.pos})") from None
    if not isinstance(value, dict):
        raise CodesignError(f"{flag}: expected a JSON object like '{{\"key\": value}}', got {type(value).__name__}")
    return value


def add_setup_args(p: argparse.ArgumentParser, command: str) -> None:
    """The core's setup options, then every installed plugin's own options.  The defaults are the
    plugins the installed plugins name for ``command`` (hook ``codesign_defaults``)."""
    d = registry.defaults(command)
    dev = d.get("device") or "none"
    p.add_argument("--human", default=d.get("human"), help=f"human plugin (default: {d.get('human')})")
    p.add_argument("--human-options", default=None, metavar="JSON", help="options of the human as a JSON object")
    p.add_argument("--device", default=dev, help=f"device plugin, or 'none' (default: {dev})")
    p.add_argument("--device-options", default=None, metavar="JSON", help="options of the device as a JSON object")
    p.add_argument("--interface", default=d.get("interface"),
                   help=f"human-device interface plugin (default: {d.get('interface')})")
    p.add_argument("--interface-options", default=None, metavar="JSON",
                   help="options of the interface as a JSON object")
    p.add_argument("--task", default=d.get("task"), help=f"task plugin (default: {d.get('task')})")
    p.add_argument("--task-options", default=None, metavar="JSON",
                   help="options of the task as a JSON object, e.g. '{\"adaptation\": {}}' (walk: a file as "
                        "recorded, without the body's posture offsets; see tasks/codesign_walk/README.md)")
    p.add_argument("--human-controller", default=d.get("human_controller"),
                   help=f"human motor controller plugin (default: {d.get('human_controller')})")
    p.add_argument("--human-controller-options", default=None, metavar="JSON",
                   help="options of the human controller as a JSON object, e.g. "
                        "'{\"force_cap\": 60, \"weights\": {\"root_xy\": 0}}' (tracking: see its README)")
    p.add_argument("--device-controller", default=None, help="device controller (default: the device's own)")
    p.add_argument("--device-controller-options", default=None, metavar="JSON",
                   help="options of the device controller as a JSON object")
    registry.plugin_manager().hook.codesign_addoption(parser=p)


def add_execution_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="parallel processes (default: all cores; with --scheduler: the cluster's threads)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port)")


def spec_from(args, defaults: bool = True) -> SetupSpec:
    """The setup the parsed options describe; ``defaults``: then the plugins' validated defaults
    (``registry.apply_spec_defaults``; a caller that changes the human afterwards applies them itself)."""
    for role in ("human", "interface", "task", "human_controller"):
        if getattr(args, role) is None:
            raise CodesignError(f"no installed plugin names a default {role.replace('_', ' ')}; "
                                f"name one with --{role.replace('_', '-')}")
    spec = SetupSpec(human=args.human, device=None if args.device in (None, "none") else args.device,
                     interface=args.interface, task=args.task, human_controller=args.human_controller,
                     device_controller=args.device_controller,
                     human_options=json_object(args.human_options, "--human-options"),
                     device_options=json_object(args.device_options, "--device-options"),
                     task_options=json_object(args.task_options, "--task-options"),
                     interface_options=json_object(args.interface_options, "--interface-options"),
                     human_controller_options=json_object(args.human_controller_options,
                                                          "--human-controller-options"),
                     device_controller_options=json_object(args.device_controller_options,
                                                           "--device-controller-options"))
    registry.plugin_manager().hook.codesign_configure_spec(args=args, spec=spec)
    return registry.apply_spec_defaults(spec) if defaults else spec


def positive(value, flag: str, kind=int):
    if value is not None and not value > 0:
        raise CodesignError(f"{flag} must be > 0, got {value}")
    return value


def run_study(parser: argparse.ArgumentParser, argv, run, table, check=None) -> int:
    """The ``main`` of a study script (``studies/``): parse ``argv``, ``check(args)``, create
    ``--out`` before the work, ``run(args)``, then write its results.json and ``table(result)``
    (``store.write_study``).  A CodesignError is one line on stderr and exit 2."""
    import sys
    from pathlib import Path

    from ..optimize.store import write_study
    try:
        args = parser.parse_args(argv)
        if check is not None:
            check(args)
        Path(args.out).mkdir(parents=True, exist_ok=True)
        result = run(args)
    except CodesignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    write_study(Path(args.out), result, table(result))
    return 0
