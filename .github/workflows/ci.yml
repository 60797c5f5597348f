name: ci

# The test suite on every supported Python, and the linter. `.ci/run` runs the same tests
# (the README's test command) on a plain machine.
on:
  push:
  pull_request:

permissions:
  contents: read

jobs:
  test:
    runs-on: ubuntu-latest
    timeout-minutes: 45
    strategy:
      fail-fast: false
      matrix:
        python-version: ["3.11", "3.12", "3.13"]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python-version }}
          cache: pip
          cache-dependency-path: pyproject.toml
      - name: The original ROS 1 rosbag (a test reads our ROS 1 bags with it)
        run: sudo apt-get update && sudo apt-get install -y python3-rosbag
      - name: Install
        run: |
          python -m pip install --upgrade pip
          pip install -e '.[test]' ruff
      - name: Tests
        run: python -m pytest
      - name: Lint
        run: ruff check avs_cli tests
        continue-on-error: false

  # Where no C compiler is, the install skips the tracker's compiled search (setup.py builds it
  # as optional) and the tracker uses its numpy search, which must give the same numbers: the
  # tracker's tests on such an install (the one that checks the compiled search was built where
  # a compiler is, deselected: a compiler is there, made unusable).
  numpy-search:
    runs-on: ubuntu-latest
    timeout-minutes: 20
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
          cache: pip
          cache-dependency-path: pyproject.toml
      - name: Install with no usable C compiler
        run: |
          python -m pip install --upgrade pip
          CC=/bin/false pip install -e '.[test]'
          python -c "import avs_cli.core.tracker as t; assert t._sad is None, 'the compiled search was built'"
      - name: The tracker's tests on the numpy search
        run: python -m pytest tests/core -k "not compiled_search_is_built"
