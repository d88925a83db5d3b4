"""`caravan-cosim export-crosscheck`: the FMI cross-check layout, and FMPy's simulate_fmu (another
importer, with its own input interpolation and stepping) lands inside the cross-check band."""
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv, read_ref_opt_file, validate_result

from caravan_cosim.cli import main
from master.crosscheck import OUTPUTS, models_dir


@pytest.fixture(scope="module")
def crosscheck_dir(build_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("crosscheck")
    assert main(["export-crosscheck", "--build", str(build_dir), "--out", str(out)]) == 0
    return out


def test_the_tree_passes_fmpys_check_of_a_vendor_repository(crosscheck_dir):
    from fmpy.cross_check.validate_vendor_repo import validate_repo
    fmu_count, _, problems = validate_repo(str(crosscheck_dir))
    assert fmu_count == 4 and problems == []
    for model in ("Car", "Caravan", "Towball", "Driver"):
        readme = (models_dir(crosscheck_dir) / model / "ReadMe.md").read_text()
        assert f"# {model}.fmu" in readme and "Case: " in readme
        # the rules: every name of a CSV's first line in double quotes, "time" first
        for csv_file in (models_dir(crosscheck_dir) / model).glob("*.csv"):
            names = csv_file.read_text().splitlines()[0].split(",")
            assert names[0] == '"time"' and all(n.startswith('"') and n.endswith('"') for n in names), csv_file


@pytest.mark.parametrize("model", ["Car", "Caravan", "Towball", "Driver"])
def test_fmpy_reproduces_each_reference_within_the_crosscheck_band(crosscheck_dir, model):
    crosscheck_dir = models_dir(crosscheck_dir) / model
    opts = read_ref_opt_file(crosscheck_dir / f"{model}_ref.opt")
    reference = read_csv(crosscheck_dir / f"{model}_ref.csv")
    inputs = read_csv(crosscheck_dir / f"{model}_in.csv")
    result = simulate_fmu(str(crosscheck_dir / f"{model}.fmu"), start_time=opts["StartTime"],
                          stop_time=opts["StopTime"], step_size=opts["StepSize"],
                          output_interval=opts["StepSize"], input=inputs, output=OUTPUTS[model.lower()])
    assert validate_result(result, reference, opts["StopTime"]) == 0
    # the case is not trivial: every reference signal moves
    moving = [n for n in reference.dtype.names[1:] if np.ptp(reference[n]) > 1e-6]
    assert moving == list(reference.dtype.names[1:])
    # and the band is tight enough to see a wrong model: a reference 20 % off is rejected
    wrong = reference.copy()
    for n in moving:
        wrong[n] = reference[n] * 1.2 + 0.2 * np.ptp(reference[n])
    assert validate_result(result, wrong, opts["StopTime"]) > 0
