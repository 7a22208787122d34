"""`road_grade_table`: the road passed as a string parameter instead of a file, through fmpy.
The truck reports the table's grades and elevation; a bad entry fails the initialization with
fmi2Error and a logged message naming the entry."""

import shutil
from ctypes import byref

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

FMI2_ERROR = 3
# 0 % from 0 m, 3 % uphill from 500 m, 2 % downhill from 1500 m.
TABLE = "0,0; 500,0.03; 1500,-0.02; 2500,0"


class Instance:
    """One instantiated FMU whose logged messages are kept."""

    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages = []

        def log(env, instance, status, category, message):
            self.messages.append(message.decode("utf-8", "replace"))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks.componentEnvironment = None
        addLoggerProxy(byref(self.callbacks))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)

    def set(self, **values):
        for k, v in values.items():
            if isinstance(v, str):
                self.fmu.setString([self.vr[k]], [v])
            else:
                self.fmu.setReal([self.vr[k]], [float(v)])

    def initialize(self):
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def initialization_error(self):
        """Initializes expecting fmi2Error; returns what was logged."""
        self.fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as err:
            self.fmu.exitInitializationMode()
        assert err.value.status == FMI2_ERROR
        return "\n".join(self.messages)

    def real(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def close(self):
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def test_truck_drives_on_the_grade_table(fmus):
    for s0, grade, elevation in [(100.0, 0.0, 0.0), (1000.0, 0.03, 15.0), (2000.0, -0.02, 20.0)]:
        truck = Instance(fmus["Truck"], "table")
        truck.set(road_grade_table=TABLE, controller="cc", s0=s0)
        truck.initialize()
        assert truck.real("grade") == pytest.approx(grade), s0
        assert truck.real("elevation") == pytest.approx(elevation), s0
        truck.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.0)
        assert truck.real("s") > s0
        truck.close()


@pytest.mark.parametrize("model", ["Truck", "LeadFollower"])
def test_a_bad_entry_fails_initialization_and_is_named(fmus, model):
    inst = Instance(fmus[model], "bad-table")
    inst.set(road_grade_table="0,0; 500,abc; 900,0.01")
    logged = inst.initialization_error()
    assert "road_grade_table entry 2" in logged and "500,abc" in logged, logged
    inst.close()


def test_lead_follower_runs_on_the_grade_table(fmus):
    ctrl = Instance(fmus["LeadFollower"], "table-follower")
    ctrl.set(road_grade_table=TABLE, v_own=22.0, s_own=0.0, radar_gap=24.0)
    ctrl.initialize()
    ctrl.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.0)
    assert ctrl.real("v_ref") > 0.0
    ctrl.close()
