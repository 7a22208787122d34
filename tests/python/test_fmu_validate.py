"""The packed FMUs are valid FMI 2.0 co-simulation FMUs."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu


@pytest.mark.parametrize("model", ["Truck", "LeadFollower"])
def test_fmpy_validation_finds_no_problem(fmus, model):
    assert validate_fmu(str(fmus[model])) == []


@pytest.mark.parametrize("model", ["Truck", "LeadFollower"])
def test_archive_layout(fmus, model):
    names = set(zipfile.ZipFile(fmus[model]).namelist())
    for required in (
        "modelDescription.xml",
        f"binaries/linux64/{model}.so",
        "resources/vecto301_long_haul_10m.csv",
        "documentation/index.html",
    ):
        assert required in names, f"{required} missing from {model}.fmu: {sorted(names)}"


@pytest.mark.parametrize("model", ["Truck", "LeadFollower"])
def test_model_description_basics(fmus, model):
    md = read_model_description(str(fmus[model]), validate=True)
    assert md.fmiVersion == "2.0"
    assert md.coSimulation.modelIdentifier == model
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert float(md.defaultExperiment.stepSize) == 1.0
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"
