"""All pluggy hook specifications of codesign, in one place: these docstrings are the contract.

A plugin is any module or object registered under the entry-point group ``codesign`` that implements
some of these hooks with ``@codesign.hookimpl``.  Each hook returns a mapping ``name -> factory``
(usually the class); factories are called with keyword options and must return an instance of the
matching interface in :mod:`codesign.interfaces`.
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
