import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import pytest

# Registers the atexit clean-up of pythonfmu's embedded interpreter state, without
# which pythonfmu 0.7.0 can abort the process at exit (master/units.py).
import master.units  # noqa: E402,F401


@pytest.fixture(scope="session")
def build_dir(tmp_path_factory):
    """The four FMUs (build_dir/fmus) and both .ssp archives, built once per test session."""
    from caravan_cosim.common import build
    out = tmp_path_factory.mktemp("build")
    build(out, quiet=True)
    return out


@pytest.fixture(scope="session")
def fmu_dir(build_dir):
    return build_dir / "fmus"


def oscillator_support():
    """The two-mass oscillator fixture module (exact solution, FMU build), loaded once."""
    import importlib.util
    name = "master_test_oscillator_support"
    if name not in sys.modules:
        path = Path(__file__).parent / "fixtures" / "oscillator" / "oscillator_support.py"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


@pytest.fixture(scope="session")
def osc_fmus(tmp_path_factory):
    return oscillator_support().build_fmus(tmp_path_factory.getbasetemp() / "master_fixture_fmus")


def _fmu_handle_fixture(file_name, instance):
    @pytest.fixture
    def handle(fmu_dir):
        from fmu_harness import FmuHandle
        h = FmuHandle(fmu_dir / file_name, instance)
        yield h
        h.close()
    return handle


# One fresh instance of each project FMU per test, in fmpy.
car = _fmu_handle_fixture("Car.fmu", "car")
caravan = _fmu_handle_fixture("Caravan.fmu", "caravan")
towball = _fmu_handle_fixture("Towball.fmu", "towball")
driver = _fmu_handle_fixture("Driver.fmu", "driver")
