"""The Python package `leadpredict` (python/, PyO3): it imports, its results are the Rust core's
on the same inputs (bitwise where the run is deterministic), and its errors carry the CLI's
messages.

The Rust references: the LeadFollower FMU (the core's predictor and MPC follower behind the FMI
C API, stepped by fmpy) for the predictor and MPC classes, and the `leadpredict` binary for the
commands and error messages.
"""

import csv
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

import leadpredict as lp
from conftest import target_dir
from fmu_platoon import GAP0, LEADER_S0, RADAR_RANGE, V0, Slave

ROOT = Path(__file__).resolve().parents[2]
ROAD = ROOT / "scenarios" / "roads" / "vecto301_long_haul_10m.csv"
# Long enough for the learning predictors to train and the classifier to decide (they learn
# from the first minutes; 600 s keeps the test at a few seconds).
DURATION_S = 600
PREDICTION_TIMES = (10, 30, 60, 150)


@pytest.fixture(scope="session")
def cli():
    """The leadpredict binary (cargo builds it if it is missing or stale)."""
    subprocess.run(["cargo", "build", "--release", "-q", "--bin", "leadpredict"], cwd=ROOT, check=True)
    return target_dir() / "release" / "leadpredict"


def cli_error(cli, *args):
    res = subprocess.run([str(cli), *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode != 0
    line = [l for l in res.stderr.splitlines() if l.startswith("error: ")][-1]
    return line[len("error: "):]


def test_road_lookups_are_the_profile():
    road = lp.Road.from_csv(ROAD)
    with open(ROAD) as f:
        data = csv.DictReader(l for l in f if not l.startswith("#"))
        rows = [(float(r["s_m"]), float(r["grade"]), float(r["elevation_m"])) for r in data]
    s, g = road.bins()
    assert len(road) == len(rows) == len(s)
    # The bins are the file's values, unrounded.
    assert np.array_equal(s, [r[0] for r in rows]) and np.array_equal(g, [r[1] for r in rows])
    mid = s[:-1] + 5.0
    assert np.array_equal(road.grade(mid), g[:-1])
    assert road.grade(float(mid[100])) == g[100]
    # Elevation is the integral of the grade: across one 10 m bin it rises by grade x 10 m.
    rise = road.elevation(s[1:]) - road.elevation(s[:-1])
    assert np.allclose(rise, g[:-1] * np.diff(s), atol=1e-9)
    # ... and matches the file's own integral (of the unrounded grades): within its 1 mm
    # rounding plus the drift of grades rounded to 1e-6, at most 0.5e-6 x 10 m per bin.
    drift = 0.0005 + len(rows) * 0.5e-6 * 10.0
    assert np.max(np.abs(road.elevation(s) - [r[2] for r in rows])) <= drift
    assert road.elevation(np.array([[s[0]]])).shape == (1, 1)


def test_truck_presets():
    assert set(lp.truck_presets()) == {"thesis", "vecto40t"}
    v = lp.truck_preset("vecto40t")
    assert v["mass_kg"] == 40000.0 and len(v["gear_ratios"]) == 12
    assert len(lp.truck_preset("thesis")["gear_ratios"]) == 1
    with pytest.raises(lp.LeadpredictError, match="unknown truck preset `x`"):
        lp.truck_preset("x")


def test_errors_carry_the_cli_messages(cli, tmp_path):
    bad_road = tmp_path / "road.csv"
    bad_road.write_text("s_m,grade\n0,0.01\n10,oops\n")
    log = tmp_path / "log.csv"
    log.write_text("t_s,position_m,speed_mps\n0,0,20\n")
    with pytest.raises(lp.LeadpredictError) as e:
        lp.Road.from_csv(bad_road)
    assert str(e.value) == cli_error(cli, "evaluate", "--log", log, "--road", bad_road,
                                     "--predictor", "auto", "--out", tmp_path / "o")
    assert f"{bad_road}:3" in str(e.value)
    bad_scenario = tmp_path / "s.toml"
    text = (ROOT / "scenarios" / "long_haul_cc.toml").read_text()
    bad_scenario.write_text(text.replace('road = "roads/', f'road = "{ROOT}/scenarios/roads/')
                            .replace("desired_gap_m = 24", "desired_gap_m = -3"))
    with pytest.raises(lp.LeadpredictError) as e:
        lp.simulate(bad_scenario)
    assert str(e.value) == cli_error(cli, "simulate", bad_scenario, "--out", tmp_path / "o")
    assert "desired_gap_m" in str(e.value)
    with pytest.raises(lp.LeadpredictError, match="unknown predictor `nope`"):
        lp.Predictor("nope", lp.Road.from_csv(ROAD))
    with pytest.raises(lp.LeadpredictError, match="unknown field `horizon`"):
        lp.MpcFollower(lp.Road.from_csv(ROAD), {"horizon": 150})
    with pytest.raises(lp.LeadpredictError, match="mpc.horizon_s"):
        lp.MpcFollower(lp.Road.from_csv(ROAD), "horizon_s = -1")
    with pytest.raises(lp.LeadpredictError, match='until_trained = "sometimes" refused'):
        lp.MpcFollower(lp.Road.from_csv(ROAD), until_trained="sometimes")


def platoon_inputs(fmus, follower, predictor, **params):
    """Steps a leader Truck, the LeadFollower FMU (with `params` set too) and a follower Truck
    plant for DURATION_S; yields per step the controller's inputs and outputs."""
    leader = Slave(fmus["Truck"], "leader")
    ctl = Slave(fmus["LeadFollower"], "controller")
    plant = Slave(fmus["Truck"], "follower")
    leader.set(controller="lacc", s0=LEADER_S0, v0=V0)
    plant.set(controller="inputs", s0=LEADER_S0 - GAP0, v0=V0)
    ctl.set(follower=follower, predictor=predictor, v_own=V0, s_own=LEADER_S0 - GAP0,
            radar_gap=GAP0, radar_relative_speed=0.0, **params)
    for s in (leader, ctl, plant):
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
    try:
        for k in range(DURATION_S):
            t = float(k)
            ls, lv = leader.real("s", "v")
            fs, fv = plant.real("s", "v")
            gap, rel = max(ls - fs, 0.0), lv - fv
            ctl.set(v_own=fv, s_own=fs, radar_gap=gap, radar_relative_speed=rel,
                    radar_target=gap <= RADAR_RANGE)
            ctl.fmu.doStep(t, 1.0)
            out = dict(zip(("torque", "brake") + tuple(f"pred{a}" for a in PREDICTION_TIMES),
                           ctl.real("engine_torque_cmd", "brake_force_cmd",
                                    *(f"v_leader_pred_{a}" for a in PREDICTION_TIMES))))
            out["believed"] = ctl.fmu.getInteger([ctl.vr["believed_controller"]])[0]
            yield t, fs, fv, gap, rel, out
            plant.set(engine_torque_cmd=out["torque"], brake_force_cmd=out["brake"])
            plant.fmu.doStep(t, 1.0)
            leader.fmu.doStep(t, 1.0)
    finally:
        for s in (leader, ctl, plant):
            s.close()


def test_predictor_is_the_cores_bitwise(fmus):
    """Python's Predictor fed what the FMU's predictor sees predicts the same speeds, bit for
    bit. Fails if observe or predict changes a number on the way (e.g. a float32 array, a
    different observation, a horizon off by one step)."""
    road = lp.Road.from_csv(ROAD)
    p = lp.Predictor("switched_greybox", road)
    compared = 0
    # The bare predictor: the FMU's follower would answer with its truck prior until trained.
    inputs = platoon_inputs(fmus, "acc", "switched_greybox", until_trained="constant")
    for t, s_own, v_own, gap, rel, fmu in inputs:
        p.observe(t, s_own + gap, max(v_own + rel, 0.0))
        pred = p.predict(150.0)
        assert pred["t"][0] == t and len(pred["v"]) == 151
        for a in PREDICTION_TIMES:
            assert pred["v"][a] == fmu[f"pred{a}"], (t, a)
            compared += 1
    assert p.is_trained, "the comparison should cover the trained predictor"
    assert compared == DURATION_S * len(PREDICTION_TIMES)


def test_mpc_follower_is_the_cores_bitwise(fmus):
    """Python's MpcFollower with the FMU's settings gives the same engine torque, brake force
    and leader prediction at every step of a closed-loop LACC platoon. Fails if the config, the
    own-truck model (its gear) or the radar reading differ from the core's."""
    road = lp.Road.from_csv(ROAD)
    f = lp.MpcFollower(road, {"desired_gap_m": GAP0, "min_gap_fraction": 0.5, "v_max_mps": 25.0},
                       predictor="auto", mass_kg=40000.0)
    solved = 0
    for t, s_own, v_own, gap, rel, fmu in platoon_inputs(fmus, "mpc", "auto"):
        c = f.command(t, s_own, v_own, gap, rel, dt_s=1.0)
        # The core asks for -inf torque (the engine's full drag, in gear); the FMU's output is
        # that clamped to its +-1e4 N.m range (TORQUE_CMD_LIMIT).
        torque = min(max(c["engine_torque_nm"], -1e4), 1e4)
        assert (torque, c["brake_force_n"]) == (fmu["torque"], fmu["brake"]), t
        assert f.predicted_leader_speed(60.0) == fmu["pred60"], t
        solved += c["status"]["qp"] == "solved"
    assert solved > 0.9 * DURATION_S
    assert f.believed_controller == "lacc"
    plan = f.plan()
    assert plan is not None and np.all(np.diff(plan["t"]) > 0) and len(plan["v"]) == len(plan["t"])


def without_timing(x):
    """A report without its wall-clock fields (the only ones that differ between two runs)."""
    if isinstance(x, dict):
        return {k: without_timing(v) for k, v in x.items() if "solve_ms" not in k}
    if isinstance(x, list):
        return [without_timing(v) for v in x]
    return x


def short_scenario(tmp_path, name, distance_m, train_until_s):
    text = (ROOT / "scenarios" / name).read_text().replace(
        'road = "roads/', f'road = "{ROOT}/scenarios/roads/')
    text = text.replace("[sim]\n", f"[sim]\ndistance_m = {distance_m}\n")
    text += f"\n[compare]\ntrain_until_s = {train_until_s}\n"
    path = tmp_path / name
    path.write_text(text)
    return path


def test_commands_return_what_the_cli_writes(cli, tmp_path):
    """simulate / compare / evaluate from Python hold exactly the CLI's JSON (same floats),
    and with `out` write the CLI's files. 6 km, trained for the first 120 s: the three modes
    differ after it, and the test stays short."""
    sc = short_scenario(tmp_path, "long_haul_lacc.toml", 6000, 120)
    subprocess.run([str(cli), "compare", sc, "--out", tmp_path / "cli"], check=True,
                   capture_output=True)
    cli_json = json.loads((tmp_path / "cli" / "compare.json").read_text())
    got = lp.compare(sc)
    assert without_timing(got) == without_timing(cli_json)
    frame = lp.frame(got)
    assert list(frame["mode"]) == ["constant", "predictor", "perfect"]

    subprocess.run([str(cli), "simulate", sc, "--out", tmp_path / "sim"], check=True,
                   capture_output=True)
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert lp.simulate(sc) == summary
    assert lp.simulate(sc, out=tmp_path / "py")["follower"] == summary["follower"]
    assert (tmp_path / "py" / "leader_log.csv").read_text() == (tmp_path / "sim" / "leader_log.csv").read_text()

    log = tmp_path / "sim" / "leader_log.csv"
    subprocess.run([str(cli), "evaluate", "--log", log, "--road", ROAD, "--predictor", "auto",
                    "--train-until", "120", "--out", tmp_path / "ev"], check=True, capture_output=True)
    ev = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    got = lp.evaluate(log, ROAD, "auto", train_until=120.0)
    ev.pop("plot")
    got.pop("plot")
    assert got == ev
