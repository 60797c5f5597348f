"""The claims page's verdict rule, on made-up compare results (no simulation)."""

from avs_cli.experiment.claims import ClaimRow, family_of, gain_of, judge


def row(label: str, verdict: str, peaks: list[float]) -> ClaimRow:
    phases = ({"name": "rest", "peak_point_error_px": 0.0, "back": True},) + tuple(
        {"name": f"{i + 1}: move", "peak_point_error_px": p, "back": verdict == "tracked"} for i, p in enumerate(peaks))
    return ClaimRow(label, family_of(label), gain_of(label), verdict, 0, None, phases, None)


def test_labels_give_family_and_gain():
    assert (family_of("eq14 all=0.3"), gain_of("eq14 all=0.3")) == ("eq14-all", 0.3)
    assert (family_of("eq14 K_a=0.9"), family_of("eq5 K_x=0.001")) == ("eq14", "eq5")


def test_the_claim_is_supported_when_eq14_is_stable_and_never_worse():
    rows = [row("eq5 K_x=0.1", "tracked", [5.0, 5.0]), row("eq5 K_x=0.9", "oscillating", [4.0, 4.0]),
            row("eq14 K_a=0.1", "tracked", [2.0, 3.0]), row("eq14 K_a=0.9", "tracked", [1.0, 1.0])]
    assert judge(rows)[0] == "supported"


def test_the_claim_is_not_supported_when_eq14_breaks_where_eq5_tracks():
    rows = [row("eq5 K_x=0.3", "tracked", [5.0]), row("eq14 K_a=0.3", "diverged", [])]
    assert judge(rows)[0] == "not supported"


def test_the_claim_is_partly_supported_when_eq14_is_stable_but_worse_in_a_phase():
    rows = [row("eq5 K_x=0.3", "tracked", [5.0, 0.3]), row("eq14 K_a=0.3", "tracked", [1.0, 3.0])]
    verdict, reasons = judge(rows)
    assert verdict == "partly supported"
    assert any("phase(s) 2" in r for r in reasons)
