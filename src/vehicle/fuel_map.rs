//! Diesel fuel map: fuel mass flow [g/h] over engine speed [rpm] and torque [Nm].
//!
//! The VECTO map is given on rows of constant engine speed with torque points that differ per row.
//! We interpolate linearly in torque within the two neighbouring rows, then linearly in speed.
//!
//! Below zero torque the engine is dragged: at or below its motoring (drag) torque the injection
//! is cut off and it uses no fuel; between the motoring torque and zero it is partly fuelled, and
//! the fuel falls linearly from the zero-torque fuel (what overcoming the engine's own friction
//! costs, 1.3-10 kg/h on this map) to 0 at the motoring torque, as VECTO's own map rows do (each
//! row starts with a drag point at 0 g/h) and as a Willans line does. The drag torque is the
//! truck's motoring curve, not the map's drag points, so a coasting truck is at exactly zero
//! fuel. Without this the fuel jumped from 0 to the zero-torque fuel at torque +0, and every
//! controller commanding about zero torque was exposed to that jump.

use std::path::Path;

use thiserror::Error;

/// The VECTO generic 12.7 L engine map shipped in `scenarios/truck/` (EUPL v1.1, (c) European Union).
pub const VECTO_GENERIC_12_7L: &str =
    include_str!("../../scenarios/truck/vecto_generic40t_2015_12.73L_fuelmap_bsfc.csv");

#[derive(Debug, Error)]
#[error("{file}:{line}: {message}")]
pub struct FuelMapError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

#[derive(Debug, Clone)]
struct Row {
    rpm: f64,
    /// (torque Nm, fuel g/h), increasing torque.
    points: Vec<(f64, f64)>,
}

#[derive(Debug, Clone)]
pub struct FuelMap {
    rows: Vec<Row>,
}

impl FuelMap {
    pub fn vecto_generic() -> FuelMap {
        FuelMap::parse(
            VECTO_GENERIC_12_7L,
            "vecto_generic40t_2015_12.73L_fuelmap_bsfc.csv",
        )
        .expect("bundled fuel map is valid")
    }

    pub fn from_csv(path: &Path) -> Result<FuelMap, FuelMapError> {
        let text = std::fs::read_to_string(path).map_err(|e| FuelMapError {
            file: path.display().to_string(),
            line: 0,
            message: e.to_string(),
        })?;
        FuelMap::parse(&text, &path.display().to_string())
    }

    /// Parses CSV with `#` comments and a header with `n_rpm`, `torque_Nm`, `fuel_g_per_h`.
    pub fn parse(text: &str, file: &str) -> Result<FuelMap, FuelMapError> {
        let err = |line: usize, message: String| FuelMapError {
            file: file.to_string(),
            line,
            message,
        };
        let mut cols: Option<[usize; 3]> = None;
        let mut rows: Vec<Row> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let Some(c) = cols else {
                let find = |w: &str| {
                    f.iter()
                        .position(|x| *x == w)
                        .ok_or_else(|| err(i + 1, format!("header lacks column `{w}`")))
                };
                cols = Some([find("n_rpm")?, find("torque_Nm")?, find("fuel_g_per_h")?]);
                continue;
            };
            let mut v = [0.0; 3];
            for (k, &ci) in c.iter().enumerate() {
                let s = f
                    .get(ci)
                    .ok_or_else(|| err(i + 1, "missing field".into()))?;
                v[k] = s
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| err(i + 1, format!("`{s}` is not a finite number")))?;
            }
            let [rpm, tq, fuel] = v;
            match rows.last_mut() {
                Some(r) if r.rpm == rpm => {
                    if tq <= r.points.last().unwrap().0 {
                        return Err(err(i + 1, "torque must increase within a speed row".into()));
                    }
                    r.points.push((tq, fuel));
                }
                Some(r) if rpm < r.rpm => {
                    return Err(err(i + 1, "engine speed rows must increase".into()));
                }
                _ => rows.push(Row {
                    rpm,
                    points: vec![(tq, fuel)],
                }),
            }
        }
        if rows.len() < 2 {
            return Err(err(0, "need at least two engine speed rows".into()));
        }
        Ok(FuelMap { rows })
    }

    fn row_fuel(row: &Row, torque: f64) -> f64 {
        let p = &row.points;
        if p.len() == 1 {
            return p[0].1;
        }
        // Extrapolate linearly past the last point (the map stops near full load).
        let i = p.partition_point(|q| q.0 <= torque).clamp(1, p.len() - 1);
        let (t0, f0) = p[i - 1];
        let (t1, f1) = p[i];
        (f0 + (f1 - f0) * (torque - t0) / (t1 - t0)).max(0.0)
    }

    /// Fuel flow [g/h] at engine speed `rpm` and engine torque `torque` [Nm], the engine's
    /// motoring torque at this speed being `motoring_nm` (negative): zero at or below it (fuel
    /// cut-off), linear from there to the zero-torque fuel (see the module docs), the map above.
    pub fn fuel_g_per_h(&self, rpm: f64, torque: f64, motoring_nm: f64) -> f64 {
        if torque <= motoring_nm || torque <= 0.0 && motoring_nm >= 0.0 {
            return 0.0;
        }
        if torque < 0.0 {
            return self.map_g_per_h(rpm, 0.0) * (torque - motoring_nm) / -motoring_nm;
        }
        self.map_g_per_h(rpm, torque)
    }

    /// The map itself at `torque` >= 0.
    fn map_g_per_h(&self, rpm: f64, torque: f64) -> f64 {
        let r = &self.rows;
        let rpm = rpm.clamp(r[0].rpm, r[r.len() - 1].rpm);
        let i = r.partition_point(|q| q.rpm <= rpm).clamp(1, r.len() - 1);
        let (a, b) = (&r[i - 1], &r[i]);
        let w = (rpm - a.rpm) / (b.rpm - a.rpm);
        (1.0 - w) * Self::row_fuel(a, torque) + w * Self::row_fuel(b, torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn bsfc_near_documented_minimum() {
        let m = FuelMap::vecto_generic();
        // Documented minimum BSFC about 182.5 g/kWh near 1200 rpm / 1600 Nm.
        let p_kw = 1600.0 * 1200.0 * std::f64::consts::TAU / 60.0 / 1000.0;
        let bsfc = m.fuel_g_per_h(1200.0, 1600.0, -165.0) / p_kw;
        assert!((bsfc - 182.5).abs() < 5.0, "bsfc {bsfc}");
        // More torque, more fuel.
        assert!(m.fuel_g_per_h(1000.0, 1500.0, -152.0) > m.fuel_g_per_h(1000.0, 1000.0, -152.0));
    }

    #[test]
    fn dragged_engine_fuel_is_continuous_and_zero_at_cut_off() {
        let m = FuelMap::vecto_generic();
        for (rpm, drag) in [(600.0, -138.0), (1200.0, -165.0), (1750.0, -240.0)] {
            // Cut-off at and below the motoring torque.
            assert_eq!(m.fuel_g_per_h(rpm, drag, drag), 0.0);
            assert_eq!(m.fuel_g_per_h(rpm, drag - 50.0, drag), 0.0);
            // Continuous at zero torque and at the motoring torque: a 0.01 Nm step moves the fuel
            // by no more than the map's steepest slope allows (about 30 g/h per Nm, so < 1 g/h).
            let at = |t: f64| m.fuel_g_per_h(rpm, t, drag);
            assert!(
                (at(1e-2) - at(-1e-2)).abs() < 1.0,
                "{rpm}: {} {}",
                at(1e-2),
                at(-1e-2)
            );
            assert!(at(drag + 1e-2) < 1.0);
            // Half way between cut-off and zero torque: half the zero-torque fuel.
            let half = at(0.5 * drag);
            assert!((half - 0.5 * at(0.0)).abs() < 1e-9 * at(0.0));
            // Nearly one line through zero torque (a Willans line from the motoring torque):
            // the dragged slope within 25 % of the map's first slope, which is why the MPC may
            // price engine drag with the traction's fuel weight (`mpc::qp::problem`).
            let drag_slope = at(0.0) / -drag;
            let first_slope = (at(200.0) - at(0.0)) / 200.0;
            let ratio = drag_slope / first_slope;
            assert!(
                (0.8..1.25).contains(&ratio),
                "{rpm}: {drag_slope} vs {first_slope}"
            );
        }
    }
    #[test]
    fn bad_map_names_line() {
        let e = FuelMap::parse("n_rpm,torque_Nm,fuel_g_per_h\n600,0,1\n600,x,2\n", "m.csv")
            .unwrap_err();
        assert!(e.to_string().starts_with("m.csv:3"), "{e}");
    }
}
