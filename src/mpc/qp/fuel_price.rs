//! The QP's price of engine force: fuel, from the truck's own fuel map, per stage.
//!
//! The plain price is engine work, `h vbar Fp` (kJ), the same per kJ in every gear, at every
//! speed and load. The VECTO map is convex in torque: in top gear at 80 km/h the marginal fuel
//! is about 45 g/MJ at zero torque and 60 g/MJ near full load (`tests` below), so the work
//! price sees a full-traction pulse as no dearer per kJ than light cruise, and the QP cannot
//! tell a steady force from a pulse it later drags off. [`FuelPrice::Map`] fits the fuel rate
//! in the stage's gear at the nominal speed as a quadratic in `Fp` over the gear's force range
//! (from the engine drag, where the fuel is cut off, to full load) and prices that, in units of
//! the work price: the fuel divided by the fuel per kJ of cruising at the reference speed, so
//! 1 kJ of work at cruise still costs about 1 and the other weights keep their meaning.

use serde::{Deserialize, Serialize};

use crate::vehicle::TruckParams;

/// How the QP prices engine force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FuelPrice {
    /// Engine work `vbar Fp` (the thesis' proxy).
    Work,
    /// Fuel from the map, quadratic in `Fp` per stage (see the module docs).
    #[default]
    Map,
}

/// Reference speed of the price's unit [m/s]: 80 km/h, the presets' cruise speed.
const REF_SPEED_MPS: f64 = 80.0 / 3.6;
/// Force samples of the least-squares fit per stage.
const FIT_SAMPLES: usize = 9;

/// The price of `Fp` [kN] over one second in a stage: `lin Fp + quad Fp^2` (kJ-equivalent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ForcePrice {
    pub(super) lin: f64,
    pub(super) quad: f64,
}

/// Fitted fuel prices of one truck.
#[derive(Debug, Clone)]
pub(super) struct FuelPricer {
    kind: FuelPrice,
    /// Fuel per kJ of engine work when cruising on level road at the reference speed [g/kJ].
    g_per_kj: f64,
}

impl FuelPricer {
    pub(super) fn new(kind: FuelPrice, p: &TruckParams) -> FuelPricer {
        let v = REF_SPEED_MPS;
        let gear = p.shift.initial_gear(p, v);
        let ke = p.k_e(gear);
        let cruise = p.resistance(v, 0.0);
        let drag = (-ke * p.coast_torque(v, gear)).max(0.0);
        // Fuel per kJ from cut-off: what the work price, which counts from the drag, stands for.
        let fuel = p.fuel_rate_gps(v, gear, cruise / ke);
        let g_per_kj = fuel / ((cruise + drag) * v / 1000.0);
        FuelPricer {
            kind,
            g_per_kj: if g_per_kj.is_finite() && g_per_kj > 0.0 {
                g_per_kj
            } else {
                f64::NAN
            },
        }
    }

    /// The price of `Fp` in `gear` at nominal speed `vbar` [m/s].
    pub(super) fn price(&self, p: &TruckParams, gear: usize, vbar: f64) -> ForcePrice {
        let work = ForcePrice {
            lin: vbar,
            quad: 0.0,
        };
        if self.kind == FuelPrice::Work || !self.g_per_kj.is_finite() {
            return work;
        }
        let ke = p.k_e(gear);
        let lo = (ke * p.coast_torque(vbar, gear)).min(0.0);
        let hi = ke * p.max_torque(vbar, gear);
        if hi <= lo || vbar < 1.0 {
            // Below 1 m/s the clutch slips and the map says nothing about the wheel force.
            return work;
        }
        // Least squares of fuel(F) = a + b F + c F^2 over [lo, hi] in kN (centred for conditioning).
        let mid = 0.5 * (lo + hi) / 1000.0;
        let half = 0.5 * (hi - lo) / 1000.0;
        let mut ata = [[0.0; 3]; 3];
        let mut atb = [0.0; 3];
        for i in 0..FIT_SAMPLES {
            let x = -1.0 + 2.0 * i as f64 / (FIT_SAMPLES - 1) as f64;
            let f_kn = mid + half * x;
            let y = p.fuel_rate_gps(vbar, gear, f_kn * 1000.0 / ke) / self.g_per_kj;
            let phi = [1.0, x, x * x];
            for r in 0..3 {
                atb[r] += phi[r] * y;
                for c in 0..3 {
                    ata[r][c] += phi[r] * phi[c];
                }
            }
        }
        let Some([_, b, c]) = solve3(ata, atb) else {
            return work;
        };
        // In F: b (F - mid) / half + c (F - mid)^2 / half^2; a convex price only.
        let quad = (c / (half * half)).max(0.0);
        let lin = b / half - 2.0 * quad * mid;
        if lin.is_finite() && quad.is_finite() {
            ForcePrice { lin, quad }
        } else {
            work
        }
    }
}

/// Solves a 3x3 system by Cramer's rule (None when singular).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut out = [0.0; 3];
    for (j, o) in out.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][j] = b[r];
        }
        *o = det(m) / d;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::presets;

    /// The fitted price, evaluated from cut-off, against the map's fuel in the same unit.
    #[test]
    fn the_map_price_follows_the_fuel_map_within_its_curvature() {
        let p = presets::vecto40t();
        let pricer = FuelPricer::new(FuelPrice::Map, &p);
        for v in [15.0, 20.0, REF_SPEED_MPS, 24.0] {
            let gear = p.shift.initial_gear(&p, v);
            let ke = p.k_e(gear);
            let pr = pricer.price(&p, gear, v);
            let drag = -ke * p.coast_torque(v, gear) / 1000.0;
            let cost = |f: f64| pr.lin * f + pr.quad * f * f;
            let full = ke * p.max_torque(v, gear) / 1000.0;
            let span = p.fuel_rate_gps(v, gear, full * 1000.0 / ke) / pricer.g_per_kj;
            for x in [0.0, 0.25, 0.5, 0.75, 1.0] {
                let f = x * full;
                let map = p.fuel_rate_gps(v, gear, f * 1000.0 / ke) / pricer.g_per_kj;
                // The map is piecewise linear between its 200 Nm points: a quadratic over the
                // whole range misses it by a few per cent of the full-load fuel, no more.
                let fitted = cost(f) - cost(-drag);
                assert!(
                    (fitted - map).abs() < 0.05 * span,
                    "v {v} F {f:.1} kN: fitted {fitted:.2} map {map:.2}"
                );
            }
            // Convex, and dearer per kN near full load than near zero torque by the map's
            // curvature (marginal fuel rising about a third from zero to full load).
            assert!(pr.quad > 0.0);
            let marginal = |f: f64| pr.lin + 2.0 * pr.quad * f;
            let rise = marginal(full) / marginal(0.0);
            assert!((1.1..1.6).contains(&rise), "v {v}: rise {rise}");
        }
        // At the reference cruise the price per kJ counted from cut-off is 1 by construction.
        let v = REF_SPEED_MPS;
        let gear = p.shift.initial_gear(&p, v);
        let pr = pricer.price(&p, gear, v);
        let ke = p.k_e(gear);
        let (cruise, drag) = (
            p.resistance(v, 0.0) / 1000.0,
            -ke * p.coast_torque(v, gear) / 1000.0,
        );
        let cost = |f: f64| pr.lin * f + pr.quad * f * f;
        let per_kj = (cost(cruise) - cost(-drag)) / ((cruise + drag) * v);
        assert!((per_kj - 1.0).abs() < 0.05, "{per_kj}");
    }

    #[test]
    fn the_work_price_is_the_nominal_speed() {
        let p = presets::vecto40t();
        let pr = FuelPricer::new(FuelPrice::Work, &p).price(&p, 11, 21.0);
        assert_eq!(
            pr,
            ForcePrice {
                lin: 21.0,
                quad: 0.0
            }
        );
    }
}
