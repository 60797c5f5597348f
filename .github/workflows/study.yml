name: study

# The reviewer's study (`avs study`, scenarios/study/): about 400 closed-loop runs, too many for
# the nightly experiments job. Weekly, one job per section in parallel (each under the 6 h limit
# of a hosted runner), then one job that gathers every section's runs and writes the page from
# them (`avs study --reuse`), kept as an artifact with the runs' indexes.
on:
  schedule:
    - cron: "41 3 * * 0"  # Sundays
  workflow_dispatch:

permissions:
  contents: read

concurrency:
  group: study-${{ github.ref }}
  cancel-in-progress: false

jobs:
  section:
    runs-on: ubuntu-latest
    timeout-minutes: 360
    strategy:
      fail-fast: false
      matrix:
        section: [central, baselines, nullspace, adaptation, statistics, seventh]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
          cache: pip
          cache-dependency-path: pyproject.toml
      - name: Install
        run: |
          python -m pip install --upgrade pip
          pip install -e '.[test]'
      - name: Runs of one section
        run: avs study --only ${{ matrix.section }} --quiet
      - name: Keep the runs
        if: success() || failure()
        uses: actions/upload-artifact@v4
        with:
          name: study-runs-${{ matrix.section }}
          path: results/study/runs/
          retention-days: 30

  page:
    needs: section
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
          cache: pip
          cache-dependency-path: pyproject.toml
      - name: Install
        run: |
          python -m pip install --upgrade pip
          pip install -e '.[test]'
      - uses: actions/download-artifact@v4
        with:
          pattern: study-runs-*
          merge-multiple: true
          path: results/study/runs/
      - name: The page, from every section's runs
        run: avs study --reuse
      - name: Keep the page
        uses: actions/upload-artifact@v4
        with:
          name: study-page-${{ github.run_id }}
          path: results/study/
          retention-days: 90
