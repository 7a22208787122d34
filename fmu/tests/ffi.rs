//! The exported C functions called directly (as an importer would, minus dlopen): call order,
//! refused values, null pointers, independent instances and reset.

use std::ffi::{c_void, CString};
use std::ptr::{null, null_mut};

use leadpredict_fmu::exports::*;
use leadpredict_fmu::fmi2::*;
use leadpredict_fmu::models::truck::vr;

fn resources_uri() -> CString {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/roads");
    let dir = dir.canonicalize().unwrap();
    CString::new(format!("file://{}", dir.display())).unwrap()
}

fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: null_mut(),
    }
}

struct Fmu {
    c: fmi2Component,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}

fn instantiate(name: &str, guid: &str) -> Fmu {
    let callbacks = Box::new(callbacks());
    let name = CString::new(name).unwrap();
    let guid = CString::new(guid).unwrap();
    let uri = resources_uri();
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            uri.as_ptr(),
            &*callbacks,
            FMI2_FALSE,
            FMI2_FALSE,
        )
    };
    assert!(!c.is_null(), "instantiation failed");
    Fmu {
        c,
        _callbacks: callbacks,
    }
}

/// A truck driven by its own cruise control.
fn truck() -> Fmu {
    let f = instantiate("truck", &leadpredict_fmu::models::truck::DEFINITION.guid());
    use_cruise_control(&f);
    f
}

fn use_cruise_control(f: &Fmu) {
    let cc = CString::new("cc").unwrap();
    let value = [cc.as_ptr()];
    assert_eq!(
        unsafe { fmi2SetString(f.c, &vr::CONTROLLER, 1, value.as_ptr()) },
        Status::Ok
    );
}

fn get_real(f: &Fmu, r: u32) -> (Status, f64) {
    let mut x = f64::NAN;
    let s = unsafe { fmi2GetReal(f.c, &r, 1, &mut x) };
    (s, x)
}

fn set_real(f: &Fmu, r: u32, x: f64) -> Status {
    unsafe { fmi2SetReal(f.c, &r, 1, &x) }
}

fn initialize(f: &Fmu) {
    assert_eq!(
        fmi2SetupExperiment(f.c, FMI2_FALSE, 0.0, 0.0, FMI2_FALSE, 0.0),
        Status::Ok
    );
    assert_eq!(fmi2EnterInitializationMode(f.c), Status::Ok);
    assert_eq!(fmi2ExitInitializationMode(f.c), Status::Ok);
}

fn run(f: &Fmu, steps: usize) -> Vec<f64> {
    (0..steps)
        .map(|k| {
            assert_eq!(fmi2DoStep(f.c, k as f64, 1.0, FMI2_TRUE), Status::Ok);
            get_real(f, vr::S).1
        })
        .collect()
}

#[test]
fn a_communication_step_beyond_the_documented_maximum_is_refused() {
    let f = truck();
    initialize(&f);
    let max = leadpredict_fmu::instance::MAX_COMMUNICATION_STEP_S;
    // Twice the maximum would run in seconds without the cap, so this fails if the cap goes.
    assert_eq!(fmi2DoStep(f.c, 0.0, 2.0 * max, FMI2_TRUE), Status::Error);
    // After an error the instance only takes reset or free; a new one steps the maximum at once.
    let g = truck();
    initialize(&g);
    assert_eq!(fmi2DoStep(g.c, 0.0, max, FMI2_TRUE), Status::Ok);
    let (_, s) = get_real(&g, vr::S);
    assert!(s > 0.5 * max * 20.0, "an hour at cruise speed, s = {s}");
}

#[test]
fn version_and_platform() {
    let v = unsafe { std::ffi::CStr::from_ptr(fmi2GetVersion()) };
    assert_eq!(v.to_str().unwrap(), "2.0");
    let p = unsafe { std::ffi::CStr::from_ptr(fmi2GetTypesPlatform()) };
    assert_eq!(p.to_str().unwrap(), "default");
}

#[test]
fn a_cruising_truck_moves_at_about_its_set_speed() {
    let f = truck();
    initialize(&f);
    let s = run(&f, 60);
    let (_, v) = get_real(&f, vr::V);
    // 60 s at ~80 km/h on a hilly road: the CC holds 22.2 m/s within a few m/s.
    assert!(s[59] > 60.0 * 15.0 && s[59] < 60.0 * 25.0, "s = {}", s[59]);
    assert!(v > 10.0 && v < 25.0, "v = {v}");
    let (st, fuel) = get_real(&f, vr::FUEL_USED);
    assert_eq!(st, Status::Ok);
    assert!(fuel > 0.0);
    let mut gear = 0;
    assert_eq!(
        unsafe { fmi2GetInteger(f.c, &vr::GEAR, 1, &mut gear) },
        Status::Ok
    );
    assert!((1..=12).contains(&gear));
    assert_eq!(fmi2Terminate(f.c), Status::Ok);
    // Outputs stay readable after termination; stepping does not.
    assert_eq!(get_real(&f, vr::V).0, Status::Ok);
    assert_eq!(fmi2DoStep(f.c, 60.0, 1.0, FMI2_TRUE), Status::Error);
}

#[test]
fn calls_out_of_order_are_refused_and_leave_the_state_alone() {
    let f = truck();
    assert_eq!(fmi2DoStep(f.c, 0.0, 1.0, FMI2_TRUE), Status::Error);
    assert_eq!(fmi2ExitInitializationMode(f.c), Status::Error);
    assert_eq!(fmi2Terminate(f.c), Status::Error);
    assert_eq!(
        get_real(&f, vr::V).0,
        Status::Error,
        "get before initialization"
    );
    assert_eq!(fmi2EnterInitializationMode(f.c), Status::Ok);
    assert_eq!(
        fmi2SetupExperiment(f.c, FMI2_FALSE, 0.0, 0.0, FMI2_FALSE, 0.0),
        Status::Error
    );
    assert_eq!(fmi2EnterInitializationMode(f.c), Status::Error);
    assert_eq!(fmi2ExitInitializationMode(f.c), Status::Ok);
    assert_eq!(fmi2EnterInitializationMode(f.c), Status::Error);
    // Parameters are fixed after initialization; outputs are never settable.
    assert_eq!(set_real(&f, vr::V_CC, 20.0), Status::Error);
    let g = truck();
    assert_eq!(set_real(&g, vr::V, 20.0), Status::Error);
    // The refused calls did not break f: it steps normally.
    assert_eq!(run(&f, 3).len(), 3);
    // Time must continue from the last communication point.
    assert_eq!(fmi2DoStep(f.c, 10.0, 1.0, FMI2_TRUE), Status::Error);
}

#[test]
fn bad_values_are_refused_and_put_the_instance_in_error() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1.0] {
        let f = truck();
        initialize(&f);
        assert_eq!(
            set_real(&f, vr::BRAKE_FORCE_CMD, bad),
            Status::Error,
            "{bad}"
        );
        assert_eq!(fmi2DoStep(f.c, 0.0, 1.0, FMI2_TRUE), Status::Error, "{bad}");
        // Reset brings it back.
        assert_eq!(fmi2Reset(f.c), Status::Ok);
        use_cruise_control(&f);
        initialize(&f);
        assert_eq!(run(&f, 2).len(), 2);
    }
    let f = truck();
    for (h, why) in [(0.0, "zero"), (-1.0, "negative"), (f64::NAN, "nan")] {
        let g = truck();
        initialize(&g);
        assert_eq!(fmi2DoStep(g.c, 0.0, h, FMI2_TRUE), Status::Error, "{why}");
    }
    assert_eq!(
        fmi2SetupExperiment(f.c, FMI2_FALSE, 0.0, f64::NAN, FMI2_FALSE, 0.0),
        Status::Error
    );
}

#[test]
fn unknown_references_and_wrong_types_are_refused() {
    let f = truck();
    initialize(&f);
    assert_eq!(get_real(&f, 9999).0, Status::Error);
    let f = truck();
    initialize(&f);
    // GEAR is an Integer.
    assert_eq!(get_real(&f, vr::GEAR).0, Status::Error);
}

#[test]
fn null_and_foreign_pointers_do_not_crash() {
    unsafe {
        fmi2FreeInstance(null_mut());
        assert_eq!(fmi2DoStep(null_mut(), 0.0, 1.0, FMI2_TRUE), Status::Error);
        let mut junk = [0u8; 64];
        let foreign = junk.as_mut_ptr() as *mut c_void;
        assert_eq!(fmi2DoStep(foreign, 0.0, 1.0, FMI2_TRUE), Status::Error);
        fmi2FreeInstance(foreign);
        let f = truck();
        initialize(&f);
        assert_eq!(fmi2GetReal(f.c, null(), 1, null_mut()), Status::Error);
        // Zero-length arrays may be null.
        let f = truck();
        initialize(&f);
        assert_eq!(fmi2GetReal(f.c, null(), 0, null_mut()), Status::Ok);
        assert_eq!(
            fmi2SetString(f.c, &vr::ROAD_FILE, 1, [null()].as_ptr()),
            Status::Error
        );
        // Instantiation with bad arguments returns null.
        let name = CString::new("x").unwrap();
        let guid = CString::new(leadpredict_fmu::models::truck::DEFINITION.guid()).unwrap();
        let cb = callbacks();
        let blank = CString::new(" \t ").unwrap();
        assert!(fmi2Instantiate(
            blank.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            null(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(
            fmi2Instantiate(null(), FMI2_CO_SIMULATION, guid.as_ptr(), null(), &cb, 0, 0).is_null()
        );
        assert!(fmi2Instantiate(
            name.as_ptr(),
            FMI2_MODEL_EXCHANGE,
            guid.as_ptr(),
            null(),
            &cb,
            0,
            0
        )
        .is_null());
        assert!(
            fmi2Instantiate(name.as_ptr(), FMI2_CO_SIMULATION, null(), null(), &cb, 0, 0).is_null()
        );
        assert!(fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            null(),
            null(),
            0,
            0
        )
        .is_null());
        let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
        assert!(fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            wrong.as_ptr(),
            null(),
            &cb,
            0,
            0
        )
        .is_null());
    }
}

#[test]
fn a_missing_resource_location_fails_at_initialization_not_with_a_crash() {
    let name = CString::new("x").unwrap();
    let guid = CString::new(leadpredict_fmu::models::truck::DEFINITION.guid()).unwrap();
    let cb = callbacks();
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            null(),
            &cb,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    assert_eq!(fmi2EnterInitializationMode(c), Status::Ok);
    assert_eq!(fmi2ExitInitializationMode(c), Status::Error);
    unsafe { fmi2FreeInstance(c) };
}

#[test]
fn instances_do_not_share_state() {
    let alone = {
        let f = truck();
        initialize(&f);
        run(&f, 20)
    };
    let a = truck();
    let b = truck();
    assert_eq!(set_real(&b, vr::V0, 15.0), Status::Ok);
    initialize(&a);
    initialize(&b);
    let mut sa = Vec::new();
    for k in 0..20 {
        assert_eq!(fmi2DoStep(a.c, k as f64, 1.0, FMI2_TRUE), Status::Ok);
        assert_eq!(fmi2DoStep(b.c, k as f64, 1.0, FMI2_TRUE), Status::Ok);
        sa.push(get_real(&a, vr::S).1);
    }
    assert_eq!(sa, alone, "instance a was influenced by instance b");
    assert!(
        get_real(&b, vr::S).1 < sa[19],
        "b started slower and must be behind"
    );
}

#[test]
fn reset_reproduces_the_first_run() {
    let f = truck();
    assert_eq!(set_real(&f, vr::V0, 18.0), Status::Ok);
    initialize(&f);
    let first = run(&f, 15);
    assert_eq!(fmi2Reset(f.c), Status::Ok);
    // Reset restores start values: set the parameters again.
    assert_eq!(
        get_real(&f, vr::V0).0,
        Status::Error,
        "get is not allowed when instantiated"
    );
    use_cruise_control(&f);
    assert_eq!(set_real(&f, vr::V0, 18.0), Status::Ok);
    initialize(&f);
    assert_eq!(run(&f, 15), first);
}

#[test]
fn variable_step_sizes_are_accepted() {
    let f = truck();
    initialize(&f);
    let mut t = 0.0;
    for h in [0.5, 1.0, 2.5, 0.1, 3.0] {
        assert_eq!(fmi2DoStep(f.c, t, h, FMI2_TRUE), Status::Ok);
        t += h;
    }
    let mut last = 0.0;
    assert_eq!(
        unsafe { fmi2GetRealStatus(f.c, FMI2_LAST_SUCCESSFUL_TIME, &mut last) },
        Status::Ok
    );
    assert!((last - 7.1).abs() < 1e-12);
}

#[test]
fn unsupported_functions_return_error() {
    let f = truck();
    initialize(&f);
    let mut state: fmi2FMUstate = null_mut();
    assert_eq!(fmi2GetFMUstate(f.c, &mut state), Status::Error);
    assert_eq!(fmi2CancelStep(f.c), Status::Error);
    let mut s = Status::Ok;
    assert_eq!(
        fmi2GetStatus(f.c, FMI2_DO_STEP_STATUS, &mut s),
        Status::Error
    );
    // ... and do not disturb the instance.
    assert_eq!(run(&f, 1).len(), 1);
}

/// A LeadFollower at 22 m/s, 1000 m along the road, `gap_m` behind its leader (not initialised).
fn lead_follower(gap_m: f64) -> Fmu {
    use leadpredict_fmu::models::lead_follower::vr as lf;
    let f = instantiate(
        "follower",
        &leadpredict_fmu::models::lead_follower::DEFINITION.guid(),
    );
    assert_eq!(set_real(&f, lf::V_OWN, 22.0), Status::Ok);
    assert_eq!(set_real(&f, lf::S_OWN, 1000.0), Status::Ok);
    assert_eq!(set_real(&f, lf::RADAR_GAP, gap_m), Status::Ok);
    f
}

#[test]
fn the_lead_follower_computes_a_command() {
    use leadpredict_fmu::models::lead_follower::vr as lf;
    let f = lead_follower(60.0);
    assert_eq!(
        set_real(&f, lf::RADAR_GAP, -1.0),
        Status::Error,
        "negative gap"
    );
    let f = lead_follower(60.0);
    initialize(&f);
    assert_eq!(fmi2DoStep(f.c, 0.0, 1.0, FMI2_TRUE), Status::Ok);
    // 36 m too far behind a leader at the same speed on a level-ish road: the follower pulls.
    let (_, torque) = get_real(&f, lf::ENGINE_TORQUE);
    let (_, brake) = get_real(&f, lf::BRAKE_FORCE_CMD);
    assert!(
        torque > 0.0 && brake == 0.0,
        "torque {torque}, brake {brake}"
    );
    // The prediction the MPC acts on: constant speed, capped where a truck like the follower
    // cannot hold 22 m/s at full traction (src/mpc/drivable.rs). Never faster than constant
    // speed; a 40 t truck at full power loses far less than 2 m/s in 10 s on a motorway grade.
    let (_, v10) = get_real(&f, lf::V_LEADER_PRED_10);
    assert!(
        v10 <= 22.0 + 1e-9 && v10 > 20.0,
        "constant-speed predictor, capped at the reach: {v10}"
    );
}

#[test]
fn steps_longer_than_the_predictors_samples_warn_once() {
    use leadpredict_fmu::models::lead_follower::vr as lf;
    let f = lead_follower(24.0);
    initialize(&f);
    // The default predictor (auto) models 1 s samples.
    assert_eq!(fmi2DoStep(f.c, 0.0, 1.0, FMI2_TRUE), Status::Ok);
    assert_eq!(fmi2DoStep(f.c, 1.0, 2.0, FMI2_TRUE), Status::Warning);
    // Said once; the step itself was taken and the instance goes on.
    assert_eq!(fmi2DoStep(f.c, 3.0, 2.0, FMI2_TRUE), Status::Ok);
    let (status, torque) = get_real(&f, lf::ENGINE_TORQUE);
    assert_eq!(status, Status::Ok);
    assert!(torque.is_finite());
}

#[test]
fn passing_the_road_end_warns_once_or_fails_when_asked() {
    // On 4644f1e the truck drove on past the profile's end on its last grade without a word.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/roads")
        .join(leadpredict_fmu::models::truck::DEFAULT_ROAD);
    let end = leadpredict::road::Road::from_csv(&path).unwrap().end();
    let near_end = |error: i32| {
        let f = truck();
        assert_eq!(set_real(&f, vr::S0, end - 50.0), Status::Ok);
        let value = [error];
        let set = unsafe { fmi2SetInteger(f.c, &vr::PAST_ROAD_END, 1, value.as_ptr()) };
        assert_eq!(set, Status::Ok);
        initialize(&f);
        f
    };
    // 50 m before the end at about 22 m/s: the third 1 s step passes it.
    let f = near_end(0);
    let statuses: Vec<Status> = (0..6)
        .map(|k| fmi2DoStep(f.c, k as f64, 1.0, FMI2_TRUE))
        .collect();
    assert_eq!(
        statuses.iter().filter(|s| **s == Status::Warning).count(),
        1
    );
    assert!(statuses
        .iter()
        .all(|s| matches!(s, Status::Ok | Status::Warning)));
    assert!(get_real(&f, vr::S).1 > end + 50.0);
    let g = near_end(1);
    let statuses: Vec<Status> = (0..6)
        .map(|k| fmi2DoStep(g.c, k as f64, 1.0, FMI2_TRUE))
        .collect();
    assert!(statuses.contains(&Status::Error), "{statuses:?}");
    // 2: the profile again from its start, without a word; the grade output past the end is
    // the profile's grade one period back.
    let road = leadpredict::road::Road::from_csv(&path).unwrap();
    let r = near_end(2);
    for k in 0..6 {
        assert_eq!(fmi2DoStep(r.c, k as f64, 1.0, FMI2_TRUE), Status::Ok);
        let s = get_real(&r, vr::S).1;
        let want = road.grade(if s > end { s - road.length() } else { s });
        assert_eq!(get_real(&r, vr::GRADE).1, want, "at s = {s}");
    }
    assert!(get_real(&r, vr::S).1 > end + 50.0);
}

#[test]
fn the_lead_follower_says_when_its_truck_passes_the_road_end() {
    use leadpredict_fmu::models::lead_follower::vr as lf;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/roads")
        .join(leadpredict_fmu::models::truck::DEFAULT_ROAD);
    let end = leadpredict::road::Road::from_csv(&path).unwrap().end();
    let run = |policy: i32| {
        let f = lead_follower(24.0);
        let value = [policy];
        let set = unsafe { fmi2SetInteger(f.c, &lf::PAST_ROAD_END, 1, value.as_ptr()) };
        assert_eq!(set, Status::Ok);
        initialize(&f);
        // The importer's plant drives on past the end at 22 m/s (s_own is its GPS), until
        // an error ends the instance.
        let mut statuses = Vec::new();
        for k in 0..4 {
            let s = end - 30.0 + 22.0 * k as f64;
            assert_eq!(set_real(&f, lf::S_OWN, s), Status::Ok);
            statuses.push(fmi2DoStep(f.c, k as f64, 1.0, FMI2_TRUE));
            if statuses.last() == Some(&Status::Error) {
                break;
            }
        }
        statuses
    };
    let held = run(0);
    assert_eq!(
        held.iter().filter(|s| **s == Status::Warning).count(),
        1,
        "{held:?}"
    );
    assert!(run(1).contains(&Status::Error));
    assert!(run(2).iter().all(|s| *s == Status::Ok));
}
