# TEMPORARY re-export, removed at merge: the module moved to roofbolter_ros.flow.
"""Old home of :mod:`roofbolter_ros.flow` (this name is that very module)."""

import sys

from roofbolter_ros import flow as _moved

sys.modules[__name__] = _moved
