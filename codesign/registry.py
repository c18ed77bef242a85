"""Plugin discovery through pluggy entry points (group ``codesign``).  The core names no plugin.

Factories may be given as ``"module:attribute"`` strings; they are imported on first use only."""
from __future__ import annotations

import functools
import importlib
from typing import Any

import pluggy

from . import hookspecs
from .errors import CodesignError

KINDS = ("humans", "devices", "interfaces", "controllers", "objectives", "tasks")
GROUP = "codesign"


@functools.lru_cache(maxsize=1)
def plugin_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager(GROUP)
    pm.add_hookspecs(hookspecs)
    pm.load_setuptools_entrypoints(GROUP)
    try:
        pm.check_pending()       # a hook implementation with no matching spec: a misspelt name
    except pluggy.PluginValidationError as exc:
        raise CodesignError(f"plugin {exc.plugin_name!r}: {str(exc).splitlines()[0]}") from None
    return pm


def _distribution_of(pm: pluggy.PluginManager, plugin: Any) -> str:
    for plug, dist in pm.list_plugin_distinfo():
        if plug is plugin:
            return f"{dist.metadata['name']} {dist.version}"
    return "(registered in process)"


def catalogue() -> dict[str, dict[str, dict[str, Any]]]:
    """kind -> name -> {"factory", "distribution", "plugin"} over every registered plugin.  Calling
    it imports no plugin implementation (string factories stay strings)."""
    pm = plugin_manager()
    out: dict[str, dict[str, dict[str, Any]]] = {k: {} for k in KINDS}
    for kind in KINDS:
        hook = getattr(pm.hook, f"codesign_{kind}")
        for impl in hook.get_hookimpls():
            provided = impl.function() or {}
            for name, factory in provided.items():
                if name in out[kind]:
                    raise CodesignError(f"{kind[:-1]} '{name}' registered twice "
                                        f"({out[kind][name]['distribution']} and {_distribution_of(pm, impl.plugin)})")
                out[kind][name] = {"factory": factory, "distribution": _distribution_of(pm, impl.plugin),
                                   "plugin": impl.plugin_name}
    return out


def resolve(factory):
    """A factory itself, or the attribute a ``"module:attribute"`` string names (imported now)."""
    if not isinstance(factory, str):
        return factory
    module, _, attr = factory.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split(".") if attr else ():
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise CodesignError(f"plugin factory {factory!r} cannot be loaded ({type(exc).__name__}: {exc})") from None
    return obj


def create(kind: str, name: str, **options):
    """Instantiate plugin ``name`` of ``kind``; unknown names raise a one-line CodesignError."""
    table = catalogue()[kind]
    if name not in table:
        known = ", ".join(sorted(table)) or "none"
        raise CodesignError(f"unknown {kind[:-1]} '{name}' (known {kind}: {known})")
    return resolve(table[name]["factory"])(**options)


def names(kind: str) -> list[str]:
    return sorted(catalogue()[kind])


#: the roles ``codesign_defaults`` names a plugin for
DEFAULT_ROLES = ("human", "device", "interface", "task", "human_controller", "objective")


def defaults(command: str = "*") -> dict:
    """The plugin each role uses in ``command`` when none is named (hook ``codesign_defaults``; per
    key the first answer wins).  A role no plugin names is a one-line CodesignError when asked for."""
    out: dict = {}
    for answer in plugin_manager().hook.codesign_defaults(command=command):
        for k, v in (answer or {}).items():
            if k not in DEFAULT_ROLES:
                raise CodesignError(f"codesign_defaults: unknown role {k!r} (known: {', '.join(DEFAULT_ROLES)})")
            out.setdefault(k, v)
    return out


def default(role: str, command: str = "*"):
    """The default plugin of one role (see :func:`defaults`)."""
    d = defaults(command)
    if role not in d:
        raise CodesignError(f"no installed plugin names a default {role.replace('_', ' ')}"
                            f"{'' if command == '*' else f' for {command}'}; name one "
                            f"(--{role.replace('_', '-')})")
    return d[role]


def apply_spec_defaults(spec):
    """Let every plugin fill in the options it has validated for ``spec``'s combination
    (hook ``codesign_spec_defaults``; only options not given).  Returns ``spec``, changed in place."""
    plugin_manager().hook.codesign_spec_defaults(spec=spec)
    return spec
