//! Acceptance tests of the target controllers (issue 2): CC holds v_CC, DHSC caps downhill speed,
//! LACC avoids braking on short downhills and cuts brake energy on the 108 km VECTO profile, and
//! the truck model matches the analytic steady state of (3.11) and converges with the step size.

use leadpredict::control::{
    ControllerKind, CruiseControl, LookAheadCruiseControl, SetSpeeds, TargetController,
};
use leadpredict::road::{Road, RoadBuilder};
use leadpredict::vehicle::{presets, Command, Truck, TruckParams};

const KMH: f64 = 1.0 / 3.6;
const DT: f64 = 0.1;

/// What a run produced.
#[derive(Debug, Clone, Default)]
struct Run {
    duration_s: f64,
    fuel_g: f64,
    brake_j: f64,
    /// (t, s, v) every step.
    trace: Vec<(f64, f64, f64)>,
}

impl Run {
    fn speeds_between(&self, a: f64, b: f64) -> impl Iterator<Item = f64> + '_ {
        self.trace
            .iter()
            .filter(move |p| p.1 >= a && p.1 <= b)
            .map(|p| p.2)
    }
}

/// Steps a truck with a controller from `s0` at `v0` until it passes `s_end` (or `t_max`).
fn drive(
    params: TruckParams,
    road: &Road,
    controller: &mut dyn TargetController,
    v0: f64,
    s_end: f64,
    dt: f64,
) -> Run {
    let mut truck = Truck::new(params, road.start(), v0);
    let mut t = 0.0;
    let mut run = Run::default();
    let t_max = 3.0 * (s_end - road.start()) / v0.max(1.0) + 600.0;
    while truck.s < s_end && t < t_max {
        let cmd = controller.command(&truck, road, t, dt);
        truck.step(road, &cmd, dt);
        t += dt;
        run.trace.push((t, truck.s, truck.v));
    }
    assert!(
        truck.s >= s_end,
        "the truck did not reach {s_end} m in {t_max} s"
    );
    run.duration_s = t;
    run.fuel_g = truck.fuel_g;
    run.brake_j = truck.brake_energy_j;
    run
}

fn controller(kind: ControllerKind, speeds: SetSpeeds) -> Box<dyn TargetController> {
    match kind {
        ControllerKind::Cc => Box::new(CruiseControl::new(speeds)),
        ControllerKind::Lacc => Box::new(LookAheadCruiseControl::new(speeds)),
    }
}

fn preset(name: &str) -> TruckParams {
    presets::by_name(name).expect("preset exists")
}

#[test]
fn cc_holds_set_speed_on_flat_road() {
    let road = RoadBuilder::new("flat", 10.0).flat(6000.0).build();
    let speeds = SetSpeeds::default();
    for name in presets::PRESET_NAMES {
        // Start 10 km/h slow so that the loop has to work; judge after it has settled (1 km).
        let mut cc = CruiseControl::new(speeds);
        let run = drive(
            preset(name),
            &road,
            &mut cc,
            speeds.v_cc - 10.0 * KMH,
            5500.0,
            DT,
        );
        let worst = run
            .speeds_between(1000.0, 5500.0)
            .map(|v| (v - speeds.v_cc).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{name}: flat road, worst |v - v_CC| after settling {:.3} km/h",
            worst / KMH
        );
        assert!(
            worst < 0.5 * KMH,
            "{name}: {:.3} km/h off v_CC",
            worst / KMH
        );
    }
}

#[test]
fn dhsc_caps_speed_on_long_steep_downhill() {
    // 3 km at -4 %: gravity (~15.7 kN) far exceeds drag and engine braking, so only the brakes
    // can hold the speed; the DHSC loop must hold v_DHSC (its PI settles within a fraction of
    // a km/h; 1 km/h allows for the transient at the top of the hill).
    let road = RoadBuilder::new("descent", 10.0)
        .flat(1000.0)
        .ramp(3000.0, -0.04)
        .flat(1000.0)
        .build();
    let speeds = SetSpeeds::default();
    for name in presets::PRESET_NAMES {
        for kind in [ControllerKind::Cc, ControllerKind::Lacc] {
            let mut c = controller(kind, speeds);
            let run = drive(preset(name), &road, c.as_mut(), speeds.v_cc, 4500.0, DT);
            let peak = run.speeds_between(0.0, 4500.0).fold(0.0, f64::max);
            let late = run.speeds_between(2500.0, 4000.0).fold(0.0, f64::max);
            eprintln!(
                "{name} {kind}: -4 % descent peak {:.2} km/h, in the second half {:.2} km/h, brake {:.2} MJ",
                peak / KMH,
                late / KMH,
                run.brake_j / 1e6
            );
            assert!(
                peak < speeds.v_dhsc + 1.0 * KMH,
                "{name} {kind}: peak {:.2} km/h",
                peak / KMH
            );
            assert!(
                (late - speeds.v_dhsc).abs() < 1.0 * KMH,
                "{name} {kind}: held {:.2} km/h",
                late / KMH
            );
            assert!(run.brake_j > 1e6, "{name} {kind}: DHSC did not brake");
        }
    }
}

#[test]
fn lacc_avoids_braking_on_a_short_downhill() {
    let road = RoadBuilder::new("short downhill", 10.0)
        .flat(4000.0)
        .ramp(600.0, -0.03)
        .flat(3000.0)
        .build();
    let speeds = SetSpeeds::default();
    for name in presets::PRESET_NAMES {
        let mut cc = CruiseControl::new(speeds);
        let mut lacc = LookAheadCruiseControl::new(speeds);
        let run_cc = drive(preset(name), &road, &mut cc, speeds.v_cc, 7000.0, DT);
        let run_lacc = drive(preset(name), &road, &mut lacc, speeds.v_cc, 7000.0, DT);
        let peak = run_lacc.speeds_between(0.0, 7000.0).fold(0.0, f64::max);
        let dip = run_lacc
            .speeds_between(0.0, 7000.0)
            .fold(f64::INFINITY, f64::min);
        eprintln!(
            "{name}: 600 m at -3 %: brake CC {:.3} MJ, LACC {:.3} MJ; fuel CC {:.1} g, LACC {:.1} g; \
             time CC {:.1} s, LACC {:.1} s; LACC speed {:.1}..{:.1} km/h",
            run_cc.brake_j / 1e6,
            run_lacc.brake_j / 1e6,
            run_cc.fuel_g,
            run_lacc.fuel_g,
            run_cc.duration_s,
            run_lacc.duration_s,
            dip / KMH,
            peak / KMH
        );
        assert!(run_cc.brake_j > 0.5e6, "{name}: CC should brake here");
        assert!(
            run_lacc.brake_j < 0.01 * run_cc.brake_j,
            "{name}: LACC braked {:.3} MJ",
            run_lacc.brake_j / 1e6
        );
        assert!(
            run_lacc.fuel_g < run_cc.fuel_g,
            "{name}: LACC used more fuel"
        );
    }
}

#[test]
fn lacc_saves_brake_energy_on_the_long_haul_profile() {
    let road = Road::from_csv(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/roads/vecto301_long_haul_10m.csv"
    ))
    .expect("long-haul profile loads");
    let speeds = SetSpeeds::default();
    // vecto40t only: the thesis preset has a single gear with 2500 Nm, so it cannot climb grades
    // above about 2.5 % ((3.11) has no steady state there) and stalls on this profile's 6 % ramps.
    let params = preset("vecto40t");
    let s_end = road.end() - 10.0;
    let mut cc = CruiseControl::new(speeds);
    let mut lacc = LookAheadCruiseControl::new(speeds);
    let run_cc = drive(params.clone(), &road, &mut cc, speeds.v_cc, s_end, DT);
    let run_lacc = drive(params, &road, &mut lacc, speeds.v_cc, s_end, DT);
    let brake_cut = 1.0 - run_lacc.brake_j / run_cc.brake_j;
    let time_change = run_lacc.duration_s / run_cc.duration_s - 1.0;
    let fuel_change = run_lacc.fuel_g / run_cc.fuel_g - 1.0;
    eprintln!(
        "vecto40t, 108 km: brake CC {:.2} MJ, LACC {:.2} MJ ({:+.1} %); fuel CC {:.2} kg, \
         LACC {:.2} kg ({:+.2} %); time CC {:.0} s, LACC {:.0} s ({:+.2} %)",
        run_cc.brake_j / 1e6,
        run_lacc.brake_j / 1e6,
        -100.0 * brake_cut,
        run_cc.fuel_g / 1e3,
        run_lacc.fuel_g / 1e3,
        100.0 * fuel_change,
        run_cc.duration_s,
        run_lacc.duration_s,
        100.0 * time_change
    );
    assert!(
        brake_cut >= 0.25,
        "brake energy cut only {:.1} %",
        100.0 * brake_cut
    );
    assert!(run_lacc.fuel_g <= run_cc.fuel_g, "LACC used more fuel");
    assert!(
        time_change.abs() <= 0.02,
        "trip time changed {:.2} %",
        100.0 * time_change
    );
}

#[test]
fn full_torque_steady_speed_matches_equation_3_11() {
    // Thesis preset: one gear and a flat 2500 Nm full-load curve, so (3.11) at full torque has
    // the closed-form steady state k_e T = k_a v^2 + k_r cos(alpha) + k_g sin(alpha).
    let params = preset("thesis");
    let torque = 2500.0;
    let full_load = Command {
        engine_torque_nm: torque,
        brake_force_n: 0.0,
    };
    for grade in [0.005, 0.01, 0.02] {
        let road = RoadBuilder::new("grade", 10.0).ramp(1000.0, grade).build();
        let alpha = grade.atan();
        let v_ss = params
            .steady_speed(torque, 0, alpha)
            .expect("a steady state exists on this grade");
        // The speed error decays with time constant m_tot / (2 k_a v) (linearised (3.11)):
        // run 12 of them from 10 m/s so that the transient has died out (e^-12 ~ 6e-6).
        let tau = params.m_tot(0) / (2.0 * params.k_a() * v_ss);
        let mut truck = Truck::new(params.clone(), 0.0, 10.0);
        let steps = (12.0 * tau / DT).ceil() as usize;
        for _ in 0..steps {
            truck.step(&road, &full_load, DT);
        }
        let rel = (truck.v - v_ss).abs() / v_ss;
        eprintln!(
            "grade {:.1} %: simulated {:.4} m/s, analytic {v_ss:.4} m/s (tau {tau:.0} s)",
            100.0 * grade,
            truck.v
        );
        assert!(rel < 1e-3, "grade {grade}: relative error {rel:e}");
    }
    // On +4 % the thesis truck has no steady state at full torque: it keeps losing speed.
    let road = RoadBuilder::new("steep", 10.0).ramp(1000.0, 0.04).build();
    assert!(params.steady_speed(torque, 0, 0.04f64.atan()).is_none());
    let mut truck = Truck::new(params.clone(), 0.0, 22.0);
    let mut last = truck.v;
    for _ in 0..300 {
        truck.step(&road, &full_load, DT);
        assert!(truck.v < last, "full torque cannot hold speed on +4 %");
        last = truck.v;
    }
}

/// Position and fuel after `t_end` seconds of CC on a hilly road at step `dt`.
fn cc_run_at_step(params: &TruckParams, road: &Road, dt: f64, t_end: f64) -> (f64, f64, f64) {
    let mut cc = CruiseControl::new(SetSpeeds::default());
    let mut truck = Truck::new(params.clone(), 0.0, SetSpeeds::default().v_cc);
    let steps = (t_end / dt).round() as usize;
    for k in 0..steps {
        let cmd = cc.command(&truck, road, k as f64 * dt, dt);
        truck.step(road, &cmd, dt);
    }
    (truck.s, truck.fuel_g, truck.v)
}

#[test]
fn integration_converges_with_the_step() {
    // RK4 alone is 4th order, but the controller samples the state and holds its command over
    // the step (zero-order hold) and saturates, so the closed loop converges only to first order
    // in dt: the 0.1 s error should be roughly ten times below the 1 s error, and both small.
    let road = RoadBuilder::new("hills", 10.0)
        .flat(500.0)
        .hills(4, 1000.0, 0.02, 500.0)
        .hills(2, 800.0, -0.025, 600.0)
        .build();
    for name in presets::PRESET_NAMES {
        let params = preset(name);
        let t_end = 450.0;
        let reference = cc_run_at_step(&params, &road, 0.01, t_end);
        let coarse = cc_run_at_step(&params, &road, 1.0, t_end);
        let fine = cc_run_at_step(&params, &road, 0.1, t_end);
        let err = |r: (f64, f64, f64)| ((r.0 - reference.0).abs(), (r.1 / reference.1 - 1.0).abs());
        let (ds_coarse, df_coarse) = err(coarse);
        let (ds_fine, df_fine) = err(fine);
        eprintln!(
            "{name}: after {t_end} s ({:.0} m): position error {ds_coarse:.3} m at 1 s, {ds_fine:.4} m at 0.1 s; \
             fuel error {:.3} % at 1 s, {:.4} % at 0.1 s",
            reference.0,
            100.0 * df_coarse,
            100.0 * df_fine
        );
        assert!(ds_coarse < 10.0, "{name}: 1 s step off by {ds_coarse} m");
        assert!(ds_fine < 1.0, "{name}: 0.1 s step off by {ds_fine} m");
        assert!(
            ds_fine < 0.3 * ds_coarse.max(1e-3),
            "{name}: no convergence"
        );
        assert!(
            df_coarse < 0.02 && df_fine < 0.002,
            "{name}: fuel {df_coarse} {df_fine}"
        );
    }
}
