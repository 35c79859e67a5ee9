# TEMPORARY re-export, removed at merge: the module moved to roofbolter_ros.yamlio.
"""Old home of :mod:`roofbolter_ros.yamlio` (this name is that very module)."""

import sys

from roofbolter_ros import yamlio as _moved

sys.modules[__name__] = _moved
