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
