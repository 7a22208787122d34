//! Diesel fuel map: fuel mass flow [g/h] over engine speed [rpm] and torque [Nm].
//!
//! The VECTO map is given on rows of constant engine speed with torque points that differ per row.
//! We interpolate linearly in torque within the two neighbouring rows, then linearly in speed.
//! Torque at or below zero with fuel cut-off (coasting, engine braking) uses no fuel.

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

    /// Fuel flow [g/h] at engine speed `rpm` and engine torque `torque` [Nm]. Zero for torque <= 0
    /// with the engine dragged (fuel cut-off).
    pub fn fuel_g_per_h(&self, rpm: f64, torque: f64) -> f64 {
        if torque <= 0.0 {
            return 0.0;
        }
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
        let bsfc = m.fuel_g_per_h(1200.0, 1600.0) / p_kw;
        assert!((bsfc - 182.5).abs() < 5.0, "bsfc {bsfc}");
        assert_eq!(m.fuel_g_per_h(1200.0, -100.0), 0.0);
        // More torque, more fuel.
        assert!(m.fuel_g_per_h(1000.0, 1500.0) > m.fuel_g_per_h(1000.0, 1000.0));
    }
    #[test]
    fn bad_map_names_line() {
        let e = FuelMap::parse("n_rpm,torque_Nm,fuel_g_per_h\n600,0,1\n600,x,2\n", "m.csv")
            .unwrap_err();
        assert!(e.to_string().starts_with("m.csv:3"), "{e}");
    }
}
