"""Run the caravan FMU in a fresh interpreter (python -I, no project on sys.path) and report
where its physics code was imported from. Used by tests/test_fmu_self_contained.py."""
import atexit, shutil, sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
d = extract(path, unzipdir=tempfile.mkdtemp())
atexit.register(shutil.rmtree, d, True)
import importlib.machinery
compiled = []                       # the FMU's modules compiled from source (none: it ships their bytecode)
_source_to_code = importlib.machinery.SourceFileLoader.source_to_code
def counting(self, data, path, *a, **k):
    if str(path).startswith(str(d)):
        compiled.append(path)
    return _source_to_code(self, data, path, *a, **k)
importlib.machinery.SourceFileLoader.source_to_code = counting
fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="caravan")
fmu.instantiate()
vr = {v.name: v.valueReference for v in md.modelVariables}
fmu.setupExperiment(startTime=0); fmu.enterInitializationMode(); fmu.exitInitializationMode()
nose = fmu.getReal([vr["static_nose_load"]])[0]
fmu.setReal([vr["hitch_fz"]], [-nose])
for i in range(10): fmu.doStep(i*0.01, 0.01)
print("load", fmu.getReal([vr["tyre_load_1"]]))
physics = [m for name, m in sys.modules.items() if name.startswith("vehicle_physics_") and "." not in name]
print("vehicle_physics from", [m.__file__ for m in physics])
print("in FMU dir:", len(physics) == 1 and physics[0].__file__.startswith(str(d)))
print("plain name imported:", "vehicle_physics" in sys.modules)
print("compiled from source:", len(compiled))
