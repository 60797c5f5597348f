name: experiments

# Every scenario under scenarios/ with its `expect:` block, as one batch (the study's sweeps in
# a job of their own), and the published claims and study pages regenerated and compared with
# the committed ones. Fails on a broken expectation or a stale page; the batch's logs, index and
# JUnit report are kept as artifacts.
on:
  push:
    branches: [main]
  schedule:
    - cron: "23 2 * * *"  # nightly
  workflow_dispatch:

permissions:
  contents: read
  checks: write  # the JUnit report's check run

concurrency:
  group: experiments-${{ github.ref }}
  cancel-in-progress: false

jobs:
  experiments:
    runs-on: ubuntu-latest
    timeout-minutes: 180
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"  # the published pages' environment (constraints.txt)
          cache: pip
          cache-dependency-path: |
            pyproject.toml
            constraints.txt
      - name: Install
        run: |
          python -m pip install --upgrade pip
          pip install -e '.[test,dask]' -c constraints.txt
      - name: Batch (every scenario, its expectations judged)
        id: batch
        run: avs batch scenarios/ --exclude scenarios/study --junit results/junit.xml --out results/batch-ci
      - name: Claims page is up to date
        if: success() || failure()
        run: avs claims --check
      - name: JUnit report
        if: success() || failure()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: results/junit.xml
          check_name: experiments (expectations)
          fail_on_failure: true
          require_tests: true
      - name: Keep the results
        if: success() || failure()
        uses: actions/upload-artifact@v4
        with:
          name: experiments-results-${{ github.run_id }}
          path: results/
          if-no-files-found: warn
          retention-days: 14

  study:
    # the study's 400 runs (no run logs written: 24.5 min on two cores here, about half on 4),
    # regenerated and compared with the committed results/study/README.md, beside the batch
    runs-on: ubuntu-latest
    timeout-minutes: 180
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"  # the published pages' environment (constraints.txt)
          cache: pip
          cache-dependency-path: |
            pyproject.toml
            constraints.txt
      - name: Install
        run: |
          python -m pip install --upgrade pip
          pip install -e '.[test]' -c constraints.txt
      - name: Study page is up to date
        run: |
          if [ -f results/study/README.md ]; then
            avs study --check --quiet
          else
            echo "::warning::no results/study/README.md committed yet: made one to download, checked nothing"
            avs study --quiet --out results/study-check-first
          fi
      - name: Keep the regenerated page
        if: success() || failure()
        uses: actions/upload-artifact@v4
        with:
          name: study-check-${{ github.run_id }}
          path: results/study-check-*/
          if-no-files-found: warn
          retention-days: 14
