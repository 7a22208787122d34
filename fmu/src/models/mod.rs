//! The models behind the FMUs and what they share.

pub mod lead_follower;
pub mod truck;

use leadpredict::road::Road;
use leadpredict::vehicle::{presets, TruckParams};

use crate::resources::user_or_resource_file;
use crate::table::{BuildContext, Values};

/// The truck preset named by a string parameter with mass and drag area overrides.
pub fn truck_params(
    values: &Values,
    preset: u32,
    mass: u32,
    cd_a: u32,
    mu: u32,
) -> Result<TruckParams, String> {
    let name = values.string(preset);
    let mut params = presets::by_name(name).ok_or_else(|| {
        format!(
            "truck_preset = {name:?} refused: known presets are {}",
            presets::PRESET_NAMES.join(", ")
        )
    })?;
    params.mass_kg = values.real(mass);
    params.cd_a_m2 = values.real(cd_a);
    params.mu = values.real(mu);
    Ok(params)
}

/// Description of the `past_road_end` parameter, the same in every model.
pub const PAST_ROAD_END_DOC: &str = "What happens when the truck passes the end of the road profile: 0 (default) the last grade is held and the step returns fmi2Warning once, with a message; 1 the step returns fmi2Error (the simulation should have ended at the road's end); 2 the profile is driven again from its start, copies laid end to end up to 2000 km (elevation continuing), then as 0";

/// How far a repeated road reaches [m]: about 24 h at 85 km/h, and a bound on its memory
/// (3 numbers per profile bin and copy).
pub const REPEATED_ROAD_M: f64 = 2.0e6;

/// What a model does past the end of its road (`past_road_end`).
pub struct RoadEnd {
    is_error: bool,
    repeated: bool,
    warned: bool,
}

/// The road of a model (see [`road_from_parameters`]), repeated when `past_road_end` = 2, and
/// what to do past its end.
pub fn road_with_end(
    values: &Values,
    road_file: u32,
    grade_table: u32,
    past_road_end: u32,
    ctx: &BuildContext,
) -> Result<(Road, RoadEnd), String> {
    let road = road_from_parameters(values, road_file, grade_table, ctx)?;
    let policy = values.integer(past_road_end);
    let end = RoadEnd {
        is_error: policy == 1,
        repeated: policy == 2,
        warned: false,
    };
    let road = if end.repeated {
        road.repeated(REPEATED_ROAD_M)
    } else {
        road
    };
    Ok((road, end))
}

impl RoadEnd {
    /// After a step that left the truck at `s`: an error (policy 1) or, once, a warning for the
    /// importer when `s` is past the road's end.
    pub fn check(&mut self, road: &Road, s: f64) -> Result<Option<String>, String> {
        if s <= road.end() || self.warned {
            return Ok(None);
        }
        let what = format!(
            "the truck passed the end of the {}road profile ({:.0} m) at s = {s:.0} m",
            if self.repeated { "repeated " } else { "" },
            road.end(),
        );
        if self.is_error {
            return Err(format!("{what} (past_road_end = 1)"));
        }
        self.warned = true;
        Ok(Some(format!("{what}; the last grade is held from here on")))
    }
}

/// The road of a model: the `road_grade_table` parameter when it is not empty (for importers
/// that pass data as parameters rather than files), else the file named by `road_file`.
pub fn road_from_parameters(
    values: &Values,
    road_file: u32,
    grade_table: u32,
    ctx: &BuildContext,
) -> Result<Road, String> {
    let table = values.string(grade_table);
    if table.trim().is_empty() {
        load_road(values.string(road_file), "road_file", ctx)
    } else {
        parse_grade_table(table, "road_grade_table")
    }
}

/// Parses `"s0,grade0;s1,grade1;..."` (positions [m] increasing, grades as fractions, blanks
/// and a trailing `;` allowed) into a road; an error names the entry (1-based) and its text.
pub fn parse_grade_table(text: &str, parameter: &str) -> Result<Road, String> {
    let mut s = Vec::new();
    let mut grade = Vec::new();
    let entries = text.trim().trim_end_matches(';').split(';');
    for (i, entry) in entries.enumerate() {
        let bad = |why: String| format!("{parameter} entry {} (`{}`): {why}", i + 1, entry.trim());
        let Some((a, b)) = entry.split_once(',') else {
            return Err(bad("expected `s_m,grade`".into()));
        };
        let number = |what: &str, x: &str| -> Result<f64, String> {
            match x.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(bad(format!("{what} `{}` is not a finite number", x.trim()))),
            }
        };
        let (sv, gv) = (number("s_m", a)?, number("grade", b)?);
        if let Some(&prev) = s.last() {
            if sv <= prev {
                return Err(bad(format!(
                    "s_m = {sv} does not increase (previous {prev})"
                )));
            }
        }
        if gv.abs() > 1.0 {
            return Err(bad(format!("grade {gv} is not a fraction in [-1, 1]")));
        }
        s.push(sv);
        grade.push(gv);
    }
    if s.len() < 2 {
        return Err(format!(
            "{parameter}: needs at least two entries `s_m,grade`, got {}",
            s.len()
        ));
    }
    Road::from_bins(parameter, s, grade).map_err(|e| format!("{parameter}: {e}"))
}

/// Loads the road profile named by a string parameter from the FMU's resources.
pub fn load_road(name: &str, parameter: &str, ctx: &BuildContext) -> Result<Road, String> {
    let path =
        user_or_resource_file(ctx.resources.as_deref(), name, parameter).map_err(|e| {
            match (&ctx.resources, &ctx.resources_problem) {
                (None, Some(problem)) => format!("{e} ({problem})"),
                _ => e,
            }
        })?;
    Road::from_csv(&path).map_err(|e| format!("{parameter}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grade_table_is_a_road_and_a_bad_entry_is_named() {
        let road = parse_grade_table(" 0,0.0; 1000, 0.02;2000,-0.01; ", "t").unwrap();
        assert_eq!(road.start(), 0.0);
        assert_eq!(road.grade(1500.0), 0.02);
        assert!((road.elevation(2000.0) - 20.0).abs() < 1e-9);
        let e = parse_grade_table("0,0;1000,abc", "road_grade_table").unwrap_err();
        assert!(
            e.contains("entry 2") && e.contains("1000,abc") && e.contains("grade"),
            "{e}"
        );
        let e = parse_grade_table("0,0;0,0.01", "t").unwrap_err();
        assert!(
            e.contains("entry 2") && e.contains("does not increase"),
            "{e}"
        );
        let e = parse_grade_table("0,0;10;20,0", "t").unwrap_err();
        assert!(e.contains("entry 2") && e.contains("s_m,grade"), "{e}");
        let e = parse_grade_table("0,0;10,1.5", "t").unwrap_err();
        assert!(e.contains("entry 2") && e.contains("[-1, 1]"), "{e}");
        assert!(parse_grade_table("0,0", "t")
            .unwrap_err()
            .contains("two entries"));
    }
}
