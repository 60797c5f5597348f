"""Published results pages say what today's code and inputs produce (their fingerprints)."""

from pathlib import Path

from testkit import ROOT

from avs_cli.experiment.fingerprint import fingerprint, normalised_source, read_stamp, stale_pages, stamp


def test_every_published_page_carries_todays_fingerprint():
    problems = stale_pages(ROOT / "results", ROOT)
    assert not problems, "\n".join(problems)


def test_the_claims_page_is_published_with_its_inputs():
    recorded = read_stamp((ROOT / "results" / "claims" / "README.md").read_text())
    assert recorded is not None and recorded.command.startswith("avs claims")
    assert "scenarios/claims/claims.yaml" in recorded.inputs and "scenarios/hosoda1998.yaml" in recorded.inputs


def test_a_changed_input_changes_the_fingerprint(tmp_path):
    (tmp_path / "a.yaml").write_text("x: 1\n")
    before = fingerprint([Path("a.yaml")], tmp_path)
    (tmp_path / "a.yaml").write_text("x: 2\n")
    assert fingerprint([Path("a.yaml")], tmp_path) != before


def test_docstrings_comments_and_blank_lines_do_not_count_but_code_does():
    base = 'def f(x):\n    """Doc."""\n    return x + 1\n'
    assert normalised_source(base) == normalised_source(
        'def f(x):\n    """Other words."""\n\n    # why\n    return x + 1\n'
    )
    assert normalised_source(base) != normalised_source(base.replace("+ 1", "+ 2"))


def test_a_stale_page_is_reported_with_the_command_that_regenerates_it(tmp_path):
    (tmp_path / "in.yaml").write_text("x: 1\n")
    page = tmp_path / "results" / "study" / "README.md"
    page.parent.mkdir(parents=True)
    page.write_text("# page\n" + stamp([Path("in.yaml")], tmp_path, "avs study").line() + "\n")
    assert stale_pages(tmp_path / "results", tmp_path) == []
    (tmp_path / "in.yaml").write_text("x: 2\n")
    assert stale_pages(tmp_path / "results", tmp_path) == [
        "results/study/README.md is stale (made by other code or inputs than today's): regenerate it with "
        "`avs study` and commit the page with its figures"]


def test_a_page_rebuilt_from_runs_of_other_code_carries_that_codes_fingerprint(tmp_path):
    (tmp_path / "in.yaml").write_text("x: 1\n")
    batch = tmp_path / "runs"
    batch.mkdir()
    (batch / "batch.json").write_text('{"code_sha256": "old code"}')
    page = tmp_path / "results" / "study" / "README.md"
    page.parent.mkdir(parents=True)
    page.write_text(stamp([Path("in.yaml")], tmp_path, "avs study", batches=[batch]).line() + "\n")
    assert "is stale" in stale_pages(tmp_path / "results", tmp_path)[0]


def _docstring_lines_by_full_walk(tree):
    """The reference: every node visited (what the statement walk must agree with)."""
    import ast

    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            value = first.value if isinstance(first, ast.Expr) else None
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                lines.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
    return lines


def test_the_docstring_walk_finds_what_a_walk_over_every_node_finds():
    import ast

    from avs_cli.experiment.fingerprint import _docstring_lines

    nested = '''"""Module."""
if True:
    def a():
        """In an if."""
else:
    class B:
        """In an else."""
        async def c(self):
            """A method."""
try:
    def d():
        "In a try."
        def e():
            """Nested."""
except ValueError:
    def f():
        """In a handler."""
finally:
    def g():
        """In finally."""
with open("x") as h:
    for i in range(2):
        while False:
            def k():
                """In loops."""
match 1:
    case 1:
        def m():
            """In a case."""
x = lambda: """not a docstring"""
'''
    tree = ast.parse(nested)
    assert _docstring_lines(tree) == _docstring_lines_by_full_walk(tree)
    assert len(_docstring_lines(tree)) == 10  # the lambda's string is not one
    for path in sorted((ROOT / "avs_cli").rglob("*.py")) + sorted((ROOT / "tests").rglob("*.py")):
        tree = ast.parse(path.read_text())
        assert _docstring_lines(tree) == _docstring_lines_by_full_walk(tree), path


def _pins() -> dict[str, str]:
    """constraints.txt as {normalised distribution name: version}."""
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[name.strip().lower().replace("_", "-")] = version.strip()
    return pins


def test_every_published_page_was_made_in_the_environment_constraints_txt_pins():
    # the same code in another environment can give other numbers: each page records where it
    # was made, and that must be what constraints.txt pins (CI installs with it)
    from avs_cli.experiment.fingerprint import NUMERIC_DISTRIBUTIONS

    pins = _pins()
    assert set(NUMERIC_DISTRIBUTIONS) <= set(pins), "constraints.txt must pin every numeric distribution"
    made_on = (ROOT / "constraints.txt").read_text().split("(Python ", 1)[1].split(",", 1)[0]
    for page in sorted((ROOT / "results").glob("*/README.md")):
        recorded = read_stamp(page.read_text())
        assert recorded is not None, page
        env = dict(recorded.environment)
        assert env, f"{page.relative_to(ROOT)} records no environment: regenerate it with `{recorded.command}`"
        wrong = {n: (env.get(n), pins[n]) for n in NUMERIC_DISTRIBUTIONS if env.get(n) != pins[n]}
        assert not wrong, (f"{page.relative_to(ROOT)} was made with {wrong} (made, pinned): regenerate it in a "
                           "virtualenv installed with -c constraints.txt, or write the constraints afresh")
        assert env["python"].startswith(made_on + "."), (env["python"], made_on)


def test_a_stamp_records_the_installed_versions_and_reads_back(tmp_path):
    import platform

    import numpy

    from avs_cli.experiment.fingerprint import footer

    (tmp_path / "in.yaml").write_text("x: 1\n")
    made = stamp([Path("in.yaml")], tmp_path, "avs study")
    env = dict(made.environment)
    assert env["numpy"] == numpy.__version__ and env["python"] == platform.python_version()
    assert read_stamp(footer(made)) == made
    assert f"numpy {numpy.__version__}" in footer(made)
    old = made.line().replace(', "environment": ' + __import__("json").dumps(env), "")  # a page from before
    assert read_stamp(old).environment == () and read_stamp(old).sha256 == made.sha256
