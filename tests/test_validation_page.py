"""docs/validation.md: its tables come from analysis.validation_page, never from a hand."""
import re

import pytest

from analysis import validation_page as vp
from analysis.fingerprint import model_fingerprint


def test_the_committed_page_was_generated_by_this_model():
    text = vp.PAGE.read_text()
    stamp = re.search(r"from model ([0-9a-f]+) -->", text)
    assert stamp and stamp.group(1) == model_fingerprint(), \
        "docs/validation.md: tables of another model; run python -m analysis.validation_page"
    assert set(vp.page_blocks(text)) == set(vp.generators())


@pytest.mark.parametrize("name", ["report-score", "baseline", "stabiliser", "linear-check", "classic", "modes",
                                  "thesis-inertia", "levers-classic"])
def test_a_committed_table_is_what_the_generator_writes(name):
    """The tables read from the report's committed CSVs (and the cheap linear ones) regenerate
    exactly: their numbers were not typed."""
    committed = vp.page_blocks(vp.PAGE.read_text())[name]
    assert committed == vp.generators()[name]().rstrip("\n") + "\n"


def test_update_rewrites_only_the_blocks_and_names_an_unknown_one(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# T\n\nprose 1.23 stays\n<!-- generated: report-score -->\nold\n<!-- end generated -->\n"
                    "tail 4.56\n")
    assert vp.update_page(page) == ["report-score"]
    text = page.read_text()
    assert "prose 1.23 stays" in text and "tail 4.56" in text and "old" not in text
    assert vp.page_blocks(text)["report-score"].startswith("**Score:")
    assert f"from model {model_fingerprint()}" in text
    page.write_text(text.replace("report-score", "made-up"))
    with pytest.raises(vp.PageError, match="unknown generated table 'made-up'"):
        vp.update_page(page)


def test_a_missing_report_is_named(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("<!-- generated: baseline -->\n<!-- end generated -->\n")
    with pytest.raises(vp.PageError, match="study.csv: missing"):
        vp.update_page(page, tmp_path / "no-report")
    assert vp.main(["--page", str(page), "--report", str(tmp_path / "no-report")]) == 2


# decimals in the hand-written prose that are not table results: data, figure and table numbers
# of the thesis, the handling test's gradients (tests/test_system_cosim.py), a difference of two
# table entries
PROSE_FACTS = {"0.885": "ball behind the rear axle [m], Appendix F", "1.43": "suspension track [m]",
               "6.22": "thesis table number", "2.14": "thesis equation number", "2.10": "thesis equation number", "6.38": "thesis figure number", "6.32": "thesis figure number",
               "1.067": "roll axis height of the parameter set thesis-program [m] (ssp/parameter_sets.toml)",
               "0.51": "lateral acceleration [g] where the caravan's inner wheel lifts on a steer-pad ramp (the command beside it)",
               "1.72": "understeer, car alone [deg/g] (test_system_cosim)",
               "1.36": "understeer, with the caravan [deg/g] (test_system_cosim)",
               "1.28": "raw steer slope, car alone [deg/g], before the kinematic steer was taken off",
               "0.94": "raw steer slope, with the caravan [deg/g], as above",
               "0.04": "spring rate x2 minus baseline at 15 m/s (probes table)",
               "0.67": "the caravan's static roll-over limit (B_t/2)/h [g], thesis §6.4 (docs/thesis_results.md)",
               "0.377": "history: the heavy caravan's 30 m/s D before the caravan's second-order terms",
               "0.191": "history: the same D with them, before the car's rows and the wheel pitch coupling",
               "1.45": "largest swing [deg] of the stabiliser's 'held' run (the command beside it)",
               "1.82": "the quasi-linear check's threshold, lower end [deg] (as 1.92)",
               "1.77": "largest swing [deg] of the stabiliser's 'let-go' run (the command beside it)",
               "1.81": "the same run's next swing [deg]",
               "1.92": "the quasi-linear check's threshold, upper end [deg] "
                       "(tests/test_stabiliser_describing_function.py, measured as the note says)"}


def test_the_prose_quotes_only_numbers_the_tables_hold():
    """A finding that quotes a number the tables no longer hold has gone stale: regenerating the
    tables after a model change makes this fail until the prose is brought up to date."""
    text = vp.PAGE.read_text()
    tables = "\n".join(vp.page_blocks(text).values())
    prose = re.sub(r"<!-- generated: [a-z-]+ -->\n.*?<!-- end generated -->", "", text, flags=re.S)
    quoted = set(re.findall(r"(?<![\w.])[-+]?\d+\.\d{2,3}(?!\d)", prose))
    stale = sorted(n for n in quoted if n not in tables and n not in PROSE_FACTS)
    assert not stale, f"docs/validation.md prose quotes numbers no table holds: {', '.join(stale)}"
