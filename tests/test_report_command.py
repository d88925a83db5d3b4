"""`caravan-cosim report`: the validation report regenerated from the studies."""
import re
from pathlib import Path

from caravan_cosim.cli import main


def test_report_gathers_the_studies_their_plots_and_the_score(tmp_path, capsys):
    out = tmp_path / "validation"
    assert main(["report", "--method", "eigen", "--only", "yaw-inertia", "towball-load", "--jobs", "1",
                 "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "## yaw-inertia" in text and "## towball-load" in text and "## mass" not in text
    m = re.search(r"Score: (\d+)/(\d+) entries", text)
    assert m and int(m.group(2)) == 4 * (2 + 3)                 # 2 + 3 cases, four speeds
    # the thesis' own numbers stand beside ours: table 6.5 at 15 m/s for 2156 kg m2 is 0.35
    row = next(ln for ln in text.splitlines() if ln.startswith("| 2156 |"))
    assert " / 0.35 (" in row and "unstable" in row
    assert (out / "yaw-inertia.png").stat().st_size > 10_000
    assert (out / "studies" / "towball-load" / "study.csv").exists()
    assert "Score:" in capsys.readouterr().out
    # a second run reuses every study row (resume) and writes the same report
    assert main(["report", "--method", "eigen", "--only", "yaw-inertia", "towball-load", "--jobs", "1",
                 "--out", str(out)]) == 0
    assert (out / "report.md").read_text() == text


def test_unknown_study_in_the_report_is_one_line_exit_2(tmp_path, capsys):
    assert main(["report", "--only", "nonsense", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nonsense" in err


def test_the_report_reruns_a_study_computed_with_another_model(tmp_path, monkeypatch):
    import analysis.report as rp
    import analysis.study_run as sr
    out = tmp_path / "v"
    assert main(["report", "--method", "eigen", "--only", "damping-rate", "--jobs", "1", "--out", str(out)]) == 0
    csv_file = out / "studies" / "damping-rate" / "study.csv"
    import csv
    with csv_file.open() as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["damping"] = "9.99"                                           # pretend an old model's numbers
    with csv_file.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for mod in (rp, sr):
        monkeypatch.setattr(mod, "model_fingerprint", lambda: "fedcba9876543210")
    assert main(["report", "--method", "eigen", "--only", "damping-rate", "--jobs", "1", "--out", str(out)]) == 0
    assert "9.99" not in csv_file.read_text()                             # recomputed, not resumed
    assert "9.99" not in (out / "report.md").read_text()


def test_the_committed_report_was_generated_by_this_model():
    """docs/validation/report.md must come from the physics and data as they are: after a physics
    change, regenerate it with `caravan-cosim report --out docs/validation`."""
    from pathlib import Path
    from analysis.fingerprint import model_fingerprint
    from analysis.study_run import study_names, study_stamp
    root = Path(__file__).resolve().parent.parent / "docs" / "validation"
    stamps = {p.parent.name: p.read_text().strip() for p in (root / "studies").glob("*/study.method")}
    assert set(stamps) == set(study_names())
    for name, stamp in stamps.items():
        method = stamp.split()[1]
        assert f"model {model_fingerprint()}" in stamp, f"{name}: computed with another model; regenerate the report"
        # and with the studies' step of today (analysis.sweep.STUDY_STEP)
        assert stamp == study_stamp(name, method), f"{name}: computed with other settings; regenerate the report"
    assert "Score:" in (root / "report.md").read_text()


def test_a_report_on_a_parameter_set_reruns_the_baselines_studies_and_spares_the_committed_one(tmp_path, capsys):
    """--parameter-set: a folder of baseline studies is rerun on the set (not resumed), the report says
    which set it is about, and the committed report's folder is refused (one line, exit 2)."""
    out = tmp_path / "validation"
    args = ["report", "--method", "eigen", "--only", "spring-rate", "--jobs", "1", "--out", str(out)]
    assert main(args) == 0
    base = (out / "report.md").read_text()
    assert main(args + ["--parameter-set", "thesis-program"]) == 0
    text = (out / "report.md").read_text()
    assert text != base and "every case on parameter set thesis-program" in text
    assert "set thesis-program" in (out / "studies" / "spring-rate" / "study.method").read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| 88820 (default) |"))
    from analysis.linear import combination, damping_row
    from master.ssp_sets import parameter_sets
    d15 = damping_row(lambda v: combination(v, dict(parameter_sets()["thesis-program"])), [15.0])[0]
    assert row.split("|")[2].strip().startswith(f"{d15:.3f} / 0.43")   # the set's D at 15 m/s, linearised
    capsys.readouterr()
    assert main(["report", "--method", "eigen", "--parameter-set", "thesis-program"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "docs/validation" in err[0]


def test_a_missing_entry_says_why_in_the_report(tmp_path):
    """An entry without our D (a case invalid on the set: the cg-height study's 1.0 m CoG below
    thesis-program's roll axis) shows the reason beside the thesis' number."""
    out = tmp_path / "validation"
    assert main(["report", "--method", "eigen", "--only", "cg-height", "--jobs", "1", "--out", str(out),
                 "--parameter-set", "thesis-program"]) == 0
    row = next(ln for ln in (out / "report.md").read_text().splitlines() if ln.startswith("| 1 |"))
    assert "– / 0.44" in row and "not valid on parameter set thesis-program" in row


def test_a_report_on_ones_own_caravan_names_every_study_it_cannot_run_and_marks_its_score(tmp_path, capsys):
    """A combination that changes what studies set is refused with every such study named and the
    --only that runs the rest; run on the rest, the report says its score is against the thesis'
    own caravan."""
    example = Path(__file__).resolve().parent.parent / "examples" / "caravan_1200kg.toml"
    assert main(["report", "--method", "eigen", "--parameters", str(example), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "cannot run on this combination: mass, yaw-inertia, roll-inertia, towball-load, wheel-track, " \
           "axle-position" in err and "(the others: --only cg-height,spring-rate," in err
    assert main(["report", "--method", "eigen", "--parameters", str(example), "--only", "spring-rate,damping-rate",
                 "--jobs", "1", "--out", str(tmp_path / "r")]) == 0
    assert "against the thesis' own caravan" in capsys.readouterr().out
    text = (tmp_path / "r" / "report.md").read_text()
    assert "This combination is not the thesis'" in text and text.index("not the thesis'") < text.index("**Score")
