"""pybullet, imported once with its C-level "build time" banner silenced.

The banner is printed to the process's stderr by the extension module itself, which would
break the CLI's promise of one clear line on error; it says nothing a user needs.
"""

from __future__ import annotations

import os
import sys


def _import_quietly():
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


pb = _import_quietly()
