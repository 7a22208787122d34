"""Hostile-input driver, run in a subprocess by test_fmu_hostile.py: random call sequences with
random values (NaN, inf, huge, negative, wrong types, unknown value references, illegal order)
against one FMU. A crash kills this process (the test sees the signal); a hang hits the test's
timeout. Prints one JSON line with counts and a sample of the logged messages.

usage: python fmu_hostile.py <fmu> <sequences> <seed>
"""

import json
import math
import random
import shutil
import sys
from ctypes import byref

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

NASTY_REALS = [math.nan, math.inf, -math.inf, 1e308, -1e308, -1.0, 0.0, 1e-320, 5e6, 22.0, 1.0]
NASTY_INTS = [0, -1, 1, 2**31 - 1, -(2**31), 42]


def main():
    fmu_path, sequences, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    rng = random.Random(seed)
    md = read_model_description(fmu_path)
    unzipdir = extract(fmu_path)
    by_type = {}
    for v in md.modelVariables:
        by_type.setdefault(v.type, []).append(v.valueReference)

    messages = []

    def log(env, instance, status, category, message):
        messages.append((status, message.decode("utf-8", "replace")))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.componentEnvironment = None
    addLoggerProxy(byref(callbacks))

    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="hostile")
    fmu.instantiate(callbacks=callbacks, loggingOn=rng.random() < 0.5)

    def vrs(kind):
        known = by_type.get(kind, [])
        pool = known + [9999, 4294967295] + sum((by_type[k] for k in by_type if k != kind), [])
        return [rng.choice(pool) for _ in range(rng.randint(0, 3))]

    t = 0.0
    actions = [
        lambda: fmu.setupExperiment(tolerance=rng.choice([None, 1e-6, -1.0, math.nan]), startTime=rng.choice([0.0, 0.0, math.nan, -5.0]), stopTime=rng.choice([None, 1e9, -1.0, math.inf])),
        fmu.enterInitializationMode,
        fmu.exitInitializationMode,
        lambda: fmu.doStep(currentCommunicationPoint=rng.choice([t, t, t, t + 1, -1.0, math.nan]), communicationStepSize=rng.choice([1.0, 1.0, 0.5, 0.0, -1.0, math.inf, math.nan, 1e-9, 30.0])),
        lambda: fmu.setReal(*(lambda r: (r, [rng.choice(NASTY_REALS) for _ in r]))(vrs("Real"))),
        lambda: fmu.setInteger(*(lambda r: (r, [rng.choice(NASTY_INTS) for _ in r]))(vrs("Integer"))),
        lambda: fmu.setBoolean(*(lambda r: (r, [rng.random() < 0.5 for _ in r]))(vrs("Boolean"))),
        lambda: fmu.setString(*(lambda r: (r, [rng.choice(["", "cc", "lacc", "inputs", "mpc", "acc", "../etc/passwd", "/etc/passwd", "nope", "vecto301_regional_delivery_10m.csv", "\u00e4" * 300, None]) for _ in r]))(vrs("String"))),
        lambda: fmu.getReal(vrs("Real")),
        lambda: fmu.getInteger(vrs("Integer")),
        lambda: fmu.getBoolean(vrs("Boolean")),
        lambda: fmu.getString(vrs("String")),
        fmu.terminate,
        fmu.reset,
        lambda: fmu.getFMUstate(),
        lambda: fmu.cancelStep(),
        lambda: fmu.getRealStatus(rng.choice([0, 1, 2, 3, 99])),
        lambda: fmu.getBooleanStatus(rng.choice([0, 1, 2, 3, 99])),
        lambda: fmu.setDebugLogging(rng.random() < 0.5, rng.choice([[], ["logEvents"], ["bogus"], ["logStatusError", "logEvents"]])),
    ]
    calls = errors = 0
    for _ in range(sequences):
        for _ in range(rng.randint(1, 30)):
            calls += 1
            try:
                rng.choice(actions)()
            except FMICallException:
                errors += 1
            except (TypeError, ValueError, OverflowError):
                pass  # rejected by ctypes before the call
            try:
                t = fmu.getRealStatus(2)  # so that some doStep calls continue correctly
            except FMICallException:
                pass
        fmu.reset()
    fmu.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    errors_logged = [m for s, m in messages if s >= 3]
    print(json.dumps({
        "calls": calls,
        "errors": errors,
        "messages": len(messages),
        "error_messages": len(errors_logged),
        "unformatted": sum(1 for _, m in messages if m == "%s" or not m.strip()),
        "sample": errors_logged[: 5],
    }))


if __name__ == "__main__":
    main()
