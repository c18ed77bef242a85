"""codesign: human-in-the-loop co-design of interactive robots on a simulated musculoskeletal human."""
from .hookspecs import hookimpl
from .interfaces import CodesignError

__version__ = "0.1.0"
__all__ = ["hookimpl", "CodesignError", "__version__"]
