"""Backwards-compatible name of :mod:`wec_client.messages` (plus the CSV helpers).

The wire contract now lives in the ``wec_client`` package (``examples/python/wec_client/``);
this module only re-exports it so that ``from wec_messages import Estimate, ...`` keeps working
when ``examples/python`` is on ``sys.path``. New code: ``from wec_client import ...``.
"""

import os as _os
import sys as _sys

_here = _os.path.dirname(_os.path.abspath(__file__))
if _here not in _sys.path:
    _sys.path.insert(0, _here)

from wec_client.formats import rust_f64, t_s_text  # noqa: E402,F401
from wec_client.messages import *  # noqa: E402,F401,F403
from wec_client.messages import __all__ as _all  # noqa: E402
from wec_client.messages import layout  # noqa: E402,F401

__all__ = [*_all, "rust_f64", "t_s_text"]
