"""Truck.fmu in fmpy against the committed FMI Cross-Check reference (fmu_crosscheck/Truck).

The reference is computed in-process by the leadpredict truck model (see the README beside it),
so a correct FMI wrapper reproduces it up to floating-point roundoff. The tolerances (relative
1e-6 plus a small absolute floor) leave room for libm differences between platforms but are
orders of magnitude below what a wrapper mistake gives: the test below checks that inputs
applied one step late already break them.
"""

import pathlib

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

CASE = pathlib.Path(__file__).parent / "fmu_crosscheck" / "Truck"
RTOL = 1e-6
ATOL = {"v": 1e-6, "s": 1e-4, "grade": 1e-9, "fuel_used": 1e-4}


def options():
    opts = {}
    for line in (CASE / "Truck_ref.opt").read_text().splitlines():
        if "," in line:
            k, v = line.split(",", 1)
            opts[k.strip()] = float(v)
    return opts


def simulate(fmu, inputs):
    o = options()
    return simulate_fmu(
        str(fmu),
        start_time=o["StartTime"],
        stop_time=o["StopTime"],
        output_interval=o["StepSize"],
        input=inputs,
        output=["v", "s", "grade", "gear", "fuel_used"],
    )


def deviations(result, ref):
    """Largest |result - ref| / (ATOL + RTOL |ref|) per output (<= 1 passes)."""
    assert np.allclose(result["time"], ref["time"])
    out = {}
    for name, atol in ATOL.items():
        out[name] = float(np.max(np.abs(result[name] - ref[name]) / (atol + RTOL * np.abs(ref[name]))))
    return out


def test_simulate_fmu_matches_the_reference(fmus):
    ref = read_csv(str(CASE / "Truck_ref.csv"))
    result = simulate(fmus["Truck"], read_csv(str(CASE / "Truck_in.csv")))
    assert len(result) == len(ref)
    dev = deviations(result, ref)
    assert all(d <= 1.0 for d in dev.values()), dev
    np.testing.assert_array_equal(result["gear"], ref["gear"])
    # The case exercises what it should: torque saturation (gear shifts), coasting, braking.
    assert len(set(ref["gear"])) >= 2
    assert ref["v"].max() - ref["v"].min() > 3.0


def test_the_tolerance_detects_a_one_step_input_delay(fmus):
    ref = read_csv(str(CASE / "Truck_ref.csv"))
    delayed = read_csv(str(CASE / "Truck_in.csv"))
    delayed["time"][1:] += 1.0  # every switch one communication step late
    dev = deviations(simulate(fmus["Truck"], delayed), ref)
    assert max(dev.values()) > 100.0, dev
