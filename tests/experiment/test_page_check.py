"""avs claims --check: a page is the committed one when its text is and its numbers agree to
their last printed digit."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from avs_cli.experiment.page_check import page_differences

PAGE = """\
| eq14 K_x=0.9 | tracked | 1.03 px | 7.4× | 112 |
fingerprint code 3f9a0c1e2b sha 12ab
verdict: partly supported
"""


def test_the_same_page_has_no_difference():
    assert page_differences(PAGE, PAGE) == []


def test_a_number_off_by_one_last_digit_is_the_same_page():
    assert page_differences(PAGE, PAGE.replace("1.03", "1.04").replace("7.4×", "7.3×").replace("112", "113")) == []


def test_a_number_off_by_two_last_digits_or_printed_otherwise_is_a_difference():
    assert page_differences(PAGE, PAGE.replace("1.03", "1.05")) == ["line 1: 1.03 -> 1.05"]
    assert page_differences(PAGE, PAGE.replace("7.4×", "7.40×")) == ["line 1: 7.4 -> 7.40"]
    assert page_differences(PAGE, PAGE.replace("112", "110")) == ["line 1: 112 -> 110"]


def test_words_verdicts_hashes_and_lines_must_be_identical():
    assert page_differences(PAGE, PAGE.replace("tracked", "sluggish"))[0].startswith("line 1: ")
    assert page_differences(PAGE, PAGE.replace("partly", "not"))[0].startswith("line 3: ")
    # digits inside a hash are text, not numbers: one changed digit there is a difference
    assert page_differences(PAGE, PAGE.replace("3f9a0c1e2b", "3f9a0c1e2c"))[0].startswith("line 2: ")
    assert page_differences(PAGE, PAGE.replace("sha 12ab", "sha 13ab"))[0].startswith("line 2: ")
    assert page_differences(PAGE, PAGE + "one more line\n") == ["3 lines committed, 4 regenerated"]


@given(st.integers(-10**6, 10**6), st.integers(0, 3), st.integers(-3, 3))
def test_numbers_agree_exactly_when_within_one_unit_of_the_last_digit(units, decimals, step):
    def show(k: int) -> str:
        return f"{k / 10**decimals:.{decimals}f}"

    a, b = f"peak {show(units)} px", f"peak {show(units + step)} px"
    assert (page_differences(a, b) == []) == (abs(step) <= 1)


def test_check_page_exits_1_on_a_difference_and_cleans_the_scratch_runs_when_equal(tmp_path, capsys):
    import pytest
    import typer

    from avs_cli.cli.common import check_page

    committed, fresh, scratch = tmp_path / "README.md", tmp_path / "fresh" / "README.md", tmp_path / "fresh"
    (scratch / "runs").mkdir(parents=True)
    committed.write_text(PAGE)
    fresh.write_text(PAGE.replace("1.03", "1.04"))
    check_page(committed, fresh, "avs claims", scratch)
    assert "to the last printed digit" in capsys.readouterr().out and not (scratch / "runs").exists()
    (scratch / "runs").mkdir()
    fresh.write_text(PAGE.replace("tracked", "sluggish"))
    with pytest.raises(typer.Exit) as exit_:
        check_page(committed, fresh, "avs claims", scratch)
    assert exit_.value.exit_code == 1 and (scratch / "runs").is_dir()  # the fresh copy is kept to look at
    assert "regenerate it with `avs claims`" in capsys.readouterr().out


def test_numbers_in_e_notation_compare_by_mantissa_at_the_same_exponent():
    assert page_differences("| 3.7e-05 ± 1e-06 |", "| 3.8e-05 ± 2e-06 |") == []
    assert page_differences("| 3.7e-05 |", "| 3.7e-06 |") == ["line 1: 3.7e-05 -> 3.7e-06"]
    assert page_differences("| 3.7e-05 |", "| 3.9e-05 |") == ["line 1: 3.7e-05 -> 3.9e-05"]
    assert page_differences("| 1.09e+03 |", "| 1.1e+03 |") == ["line 1: 1.09e+03 -> 1.1e+03"]
