"""The C part of the package: the tracker's exact SAD search (avs_cli/core/_sad.c).

Everything else is in pyproject.toml. The extension is optional: where it cannot be built (no C
compiler), the install goes on and the tracker uses its numpy search, which gives the same
numbers (avs_cli/core/tracker.py).
"""

import sys

from setuptools import Extension, setup

flags = [] if sys.platform == "win32" else ["-O3"]
setup(ext_modules=[Extension("avs_cli.core._sad", ["avs_cli/core/_sad.c"], optional=True, extra_compile_args=flags)])
