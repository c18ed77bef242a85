"""All pluggy hook specifications of codesign, in one place: these docstrings are the contract.

A plugin is any module registered under the entry-point group ``codesign`` that implements some of
these hooks with ``@codesign.hookimpl``.  The six ``codesign_<kind>s`` hooks return a mapping
``name -> factory``; a factory is a callable (usually the class) or, better, a string
``"package.module:attribute"`` that the registry imports only when the plugin is instantiated, so
listing plugins or running a command that does not use one never imports its dependencies (torch,
for the RL policy).  Factories are called with keyword options and return an instance of the
matching contract in :mod:`codesign.interfaces`.

Two more hooks let a plugin contribute command-line options to the setup commands (``simulate``,
``validate``, ``run``, ``compare``), as pytest's ``pytest_addoption`` does, and one lets a plugin
fill in the options it has validated for a combination of plugins (``codesign_spec_defaults``).
``codesign_defaults`` names the plugins a command uses when the user names none, so the core itself
names no plugin.  A hook name that is
not declared here is refused when plugins load (pluggy's ``check_pending``), so a misspelt hook
fails loudly instead of being ignored.
"""
import pluggy

hookspec = pluggy.HookspecMarker("codesign")
hookimpl = pluggy.HookimplMarker("codesign")


@hookspec
def codesign_humans():
    """Return {name: factory} of :class:`codesign.interfaces.Human` implementations."""


@hookspec
def codesign_devices():
    """Return {name: factory} of :class:`codesign.interfaces.Device` implementations."""


@hookspec
def codesign_interfaces():
    """Return {name: factory} of :class:`codesign.interfaces.Interface` implementations."""


@hookspec
def codesign_controllers():
    """Return {name: factory} of :class:`codesign.interfaces.Controller` implementations
    (human motor controllers and device controllers alike; each declares its ``role``)."""


@hookspec
def codesign_objectives():
    """Return {name: factory} of :class:`codesign.interfaces.Objective` implementations."""


@hookspec
def codesign_tasks():
    """Return {name: factory} of :class:`codesign.interfaces.Task` implementations."""


@hookspec
def codesign_addoption(parser):
    """Add this plugin's options to a setup command's ``argparse`` parser (``parser.add_argument``).
    Use a ``default`` of ``None`` so that :func:`codesign_configure_spec` can tell "not given"."""


@hookspec
def codesign_configure_spec(args, spec):
    """Copy this plugin's parsed options from ``args`` (an ``argparse.Namespace``) into ``spec``
    (a :class:`codesign.sim.setup.SetupSpec`: its ``human_options``, ``task_options``,
    ``interface_options``, ``human_controller_options`` dicts).  Called after the core options."""


@hookspec
def codesign_spec_defaults(spec):
    """Fill in the options this plugin has validated for ``spec``'s combination of plugins (e.g. a
    human's settings for walking with a controller) where the user gave none: ``setdefault`` on the
    spec's option dicts, never overwriting a given value (an explicit ``None`` counts as given).
    The setup commands call it on every new setup, after :func:`codesign_configure_spec`; a resumed
    run keeps the options stored in its run.json.  Python callers: ``registry.apply_spec_defaults``."""


@hookspec
def codesign_defaults(command):
    """The plugins ``command`` uses when the user names none: a dict with any of the keys ``human``,
    ``device`` (``None``: no device), ``interface``, ``task``, ``human_controller`` and
    ``objective``.  ``command`` is a command's name (``"simulate"``, ``"fit-human"``, ...) or
    ``"*"`` for a setup built without one (a Python ``SetupSpec()``).  Per key the first answer wins,
    in pluggy's call order (the plugin registered last answers first), so an installed plugin can
    change a default; the built-in walking study (``codesign_walk``) gives the platform's.
    Python callers: ``registry.defaults``."""
