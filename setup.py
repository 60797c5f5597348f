"""The C part of the package: the tracker's exact SAD search and its refinement
(avs_cli/core/_sad.c), and the quick loss check of the recovery (avs_cli/core/_consistency.c).

Everything else is in pyproject.toml. Both extensions are optional: where they cannot be built (no C
compiler), the install goes on and the tracker uses its numpy search and the Python check, which give
the same numbers (avs_cli/core/tracker.py, recovery.py).
"""

import sys

from setuptools import Extension, setup

# no fused multiply-add: the C arithmetic must round as Python's (the tracker's sub-pixel vertex)
flags = [] if sys.platform == "win32" else ["-O3", "-ffp-contract=off"]
setup(ext_modules=[
    Extension("avs_cli.core._sad", ["avs_cli/core/_sad.c"], optional=True, extra_compile_args=flags),
    Extension("avs_cli.core._consistency", ["avs_cli/core/_consistency.c"], optional=True, extra_compile_args=flags),
])
