//! Road profiles: grade, road angle and elevation by distance along the road.
//!
//! A profile is a sequence of bins `[s_i, s_{i+1})` with a constant grade (rise/run) in each bin,
//! the layout of the VECTO mission cycles shipped in `scenarios/roads/`. Elevation is the exact
//! integral of that piecewise-constant grade, so it is piecewise linear and continuous.
//! Beyond the last bin the last grade continues (so previews past the end stay defined).

use std::path::{Path, PathBuf};

use thiserror::Error;

#[derive(Debug, Error)]
pub enum RoadError {
    // `error`, not `source`: the message already says it, and a source would print it twice.
    #[error("{file}: cannot read: {error}")]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{file}:{line}: {message}")]
    Format {
        file: PathBuf,
        line: usize,
        message: String,
    },
    #[error("road profile: {0}")]
    Invalid(String),
}

/// A bin's road angle with its cosine and sine, computed once per bin: the resistance models
/// ask for them at every integration step (atan and sincos were 13 % of a SUMO run's CPU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slope {
    /// alpha = atan(grade) [rad].
    pub angle: f64,
    pub cos: f64,
    pub sin: f64,
}

impl Slope {
    pub fn of_angle(angle: f64) -> Slope {
        let (sin, cos) = angle.sin_cos();
        Slope { angle, cos, sin }
    }
}

/// A road profile with piecewise-constant grade.
#[derive(Debug, Clone)]
pub struct Road {
    /// Start of each bin [m], strictly increasing, `s[0] == 0` is not required.
    s: Vec<f64>,
    /// Grade of each bin (rise/run).
    grade: Vec<f64>,
    /// Elevation at the start of each bin [m].
    elevation: Vec<f64>,
    /// Road angle of each bin, with its cosine and sine.
    slopes: Vec<Slope>,
    /// Length of the last bin [m] (the typical bin length).
    last_len: f64,
    /// Mean bin length [m], from which [`Road::bin`] guesses a position's bin.
    mean_len: f64,
    name: String,
}

impl Road {
    /// Builds a road from bin starts and grades. Elevation starts at 0.
    pub fn from_bins(name: &str, s: Vec<f64>, grade: Vec<f64>) -> Result<Road, RoadError> {
        if s.len() != grade.len() || s.is_empty() {
            return Err(RoadError::Invalid(format!(
                "{name}: need as many bin starts as grades and at least one bin"
            )));
        }
        for (i, w) in s.windows(2).enumerate() {
            if w[1] <= w[0] || w[1].is_nan() {
                return Err(RoadError::Invalid(format!(
                    "{name}: bin {} starts at {} m, not after {} m",
                    i + 1,
                    w[1],
                    w[0]
                )));
            }
        }
        if let Some(i) = grade.iter().position(|g| !g.is_finite() || g.abs() > 1.0) {
            return Err(RoadError::Invalid(format!(
                "{name}: bin {i} has grade {} (must be finite, |grade| <= 1)",
                grade[i]
            )));
        }
        let last_len = if s.len() >= 2 {
            s[s.len() - 1] - s[s.len() - 2]
        } else {
            10.0
        };
        let mut elevation = Vec::with_capacity(s.len());
        let mut z = 0.0;
        for i in 0..s.len() {
            elevation.push(z);
            let len = if i + 1 < s.len() {
                s[i + 1] - s[i]
            } else {
                last_len
            };
            z += grade[i] * len;
        }
        let slopes = grade.iter().map(|g| Slope::of_angle(g.atan())).collect();
        let mean_len = if s.len() >= 2 {
            (s[s.len() - 1] - s[0]) / (s.len() - 1) as f64
        } else {
            last_len
        };
        Ok(Road {
            s,
            grade,
            elevation,
            slopes,
            last_len,
            mean_len,
            name: name.to_string(),
        })
    }

    /// Loads a CSV profile with `#` comment lines and a header containing `s_m` and `grade`
    /// (other columns are ignored). Errors name the file and the 1-based line.
    pub fn from_csv(path: impl AsRef<Path>) -> Result<Road, RoadError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| RoadError::Io {
            file: path.to_path_buf(),
            error,
        })?;
        let name = path
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "road".into());
        Self::parse_csv(&text, path, &name)
    }

    /// Parses profile CSV text; `file` is only used in error messages.
    pub fn parse_csv(text: &str, file: &Path, name: &str) -> Result<Road, RoadError> {
        let err = |line: usize, message: String| RoadError::Format {
            file: file.to_path_buf(),
            line,
            message,
        };
        let mut s = Vec::new();
        let mut grade = Vec::new();
        let mut columns: Option<(usize, usize, usize)> = None; // (s, grade, ncols)
                                                               // Spreadsheets write a UTF-8 byte order mark before the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (idx, raw) in text.lines().enumerate() {
            let line_no = idx + 1;
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let Some((is, ig, ncols)) = columns else {
                let find = |want: &str| fields.iter().position(|f| *f == want);
                let is = find("s_m").ok_or_else(|| {
                    err(
                        line_no,
                        format!("header lacks column `s_m` (found: {line})"),
                    )
                })?;
                let ig = find("grade").ok_or_else(|| {
                    err(
                        line_no,
                        format!("header lacks column `grade` (found: {line})"),
                    )
                })?;
                columns = Some((is, ig, fields.len()));
                continue;
            };
            if fields.len() < ncols {
                return Err(err(
                    line_no,
                    format!("expected {ncols} fields, found {}", fields.len()),
                ));
            }
            let num = |i: usize, what: &str| -> Result<f64, RoadError> {
                let v: f64 = fields[i]
                    .parse()
                    .map_err(|_| err(line_no, format!("{what} `{}` is not a number", fields[i])))?;
                if !v.is_finite() {
                    return Err(err(line_no, format!("{what} is {v}")));
                }
                Ok(v)
            };
            let sv = num(is, "s_m")?;
            let gv = num(ig, "grade")?;
            if let Some(&prev) = s.last() {
                if sv <= prev {
                    return Err(err(
                        line_no,
                        format!("s_m = {sv} does not increase (previous {prev})"),
                    ));
                }
            }
            if gv.abs() > 1.0 {
                return Err(err(
                    line_no,
                    format!("grade {gv} is not a fraction in [-1, 1]"),
                ));
            }
            s.push(sv);
            grade.push(gv);
        }
        if columns.is_none() {
            return Err(err(1, "no header line with `s_m,grade` found".into()));
        }
        if s.len() < 2 {
            return Err(err(
                text.lines().count(),
                "need at least two data rows".into(),
            ));
        }
        Road::from_bins(name, s, grade)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether every bin is level (e.g. a SUMO network built without heights).
    pub fn is_flat(&self) -> bool {
        self.grade.iter().all(|&g| g == 0.0)
    }

    /// Start of the profile [m].
    pub fn start(&self) -> f64 {
        self.s[0]
    }

    /// End of the profile [m] (end of the last bin).
    pub fn end(&self) -> f64 {
        self.s[self.s.len() - 1] + self.last_len
    }

    pub fn length(&self) -> f64 {
        self.end() - self.start()
    }

    /// The bin holding `s`: the last bin start <= `s` (the first bin before the road).
    fn bin(&self, s: f64) -> usize {
        if s <= self.s[0] {
            return 0;
        }
        // The profiles' bins are (near) equal: guess from the mean length and step to the bin,
        // a few steps at most; else search. The same bin as the search, in a few loads (every
        // grade look-up of the predictors and the MPC comes here).
        let n = self.s.len();
        let mut i = (((s - self.s[0]) / self.mean_len) as usize).min(n - 1);
        for _ in 0..4 {
            if i + 1 < n && self.s[i + 1] <= s {
                i += 1;
            } else if self.s[i] > s {
                // i > 0: s[0] < s.
                i -= 1;
            } else {
                return i;
            }
        }
        self.s.partition_point(|&x| x <= s).saturating_sub(1)
    }

    /// Grade (rise/run) at distance `s`.
    pub fn grade(&self, s: f64) -> f64 {
        self.grade[self.bin(s)]
    }

    /// Road angle alpha(s) = atan(grade) [rad].
    pub fn angle(&self, s: f64) -> f64 {
        self.slopes[self.bin(s)].angle
    }

    /// The smallest and largest road angle over the bins from `a` to `b` (`a <= b`) [rad].
    pub fn angle_range(&self, a: f64, b: f64) -> (f64, f64) {
        let (i, j) = (self.bin(a), self.bin(b));
        self.slopes[i..=j.max(i)]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q.angle), hi.max(q.angle))
            })
    }

    /// The bins from the one holding `s` on: each bin's start [m] and road angle [rad].
    pub fn angles_from(&self, s: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let first = self.bin(s);
        self.s[first..]
            .iter()
            .zip(&self.slopes[first..])
            .map(|(&start, q)| (start, q.angle))
    }

    /// Road angle at distance `s` with its cosine and sine.
    pub fn slope(&self, s: f64) -> Slope {
        self.slopes[self.bin(s)]
    }

    /// [`Road::slope`] at each of `positions`, which must not decrease: one search, then a walk
    /// along the bins (a look-ahead plan reads 150 positions 20 m apart).
    pub fn slopes_along(&self, positions: impl IntoIterator<Item = f64>) -> Vec<Slope> {
        let mut positions = positions.into_iter().peekable();
        let mut i = positions.peek().map_or(0, |&s| self.bin(s));
        positions
            .map(|s| {
                debug_assert!(s.is_nan() || s >= self.s[i] || i == 0, "positions decrease");
                while i + 1 < self.s.len() && self.s[i + 1] <= s {
                    i += 1;
                }
                self.slopes[i]
            })
            .collect()
    }

    /// Elevation at distance `s` [m], continuous and piecewise linear.
    pub fn elevation(&self, s: f64) -> f64 {
        let i = self.bin(s);
        self.elevation[i] + self.grade[i] * (s - self.s[i])
    }

    /// Mean grade over [a, b] (exact: elevation difference over distance).
    pub fn mean_grade(&self, a: f64, b: f64) -> f64 {
        if (b - a).abs() < 1e-9 {
            return self.grade(a);
        }
        (self.elevation(b) - self.elevation(a)) / (b - a)
    }

    /// Road angles sampled every `ds` metres over `[s, s + length]` (inclusive of both ends).
    pub fn preview_angles(&self, s: f64, length: f64, ds: f64) -> Vec<f64> {
        let n = (length / ds).floor() as usize;
        (0..=n).map(|k| self.angle(s + k as f64 * ds)).collect()
    }

    /// This profile driven again and again: copies laid end to end (each starting where the
    /// previous one ends, elevation continuing) until the road is at least `min_length` m long.
    /// The grade jumps at each seam from the profile's last grade to its first, as a real loop
    /// of the same road would.
    pub fn repeated(&self, min_length: f64) -> Road {
        let period = self.length();
        let copies = (min_length / period).ceil().max(1.0) as usize;
        let n = self.s.len();
        let mut s = Vec::with_capacity(n * copies);
        let mut grade = Vec::with_capacity(n * copies);
        for k in 0..copies {
            s.extend(self.s.iter().map(|x| x + k as f64 * period));
            grade.extend_from_slice(&self.grade);
        }
        let mut road = Road::from_bins(&self.name, s, grade)
            .expect("copies of a valid profile laid end to end stay valid");
        // from_bins takes the last bin's length from the one before it; keep the profile's own.
        road.last_len = self.last_len;
        road
    }

    /// Bin starts and grades (for exporters such as the SUMO network builder).
    pub fn bins(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.s.iter().copied().zip(self.grade.iter().copied())
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }
}

/// Synthetic roads for tests and studies, built from level and constant-grade segments.
#[derive(Debug, Clone)]
pub struct RoadBuilder {
    ds: f64,
    segments: Vec<(f64, f64)>, // (length m, grade)
    name: String,
}

impl RoadBuilder {
    /// A builder with bins of `ds` metres.
    pub fn new(name: &str, ds: f64) -> Self {
        RoadBuilder {
            ds,
            segments: Vec::new(),
            name: name.into(),
        }
    }

    pub fn flat(mut self, length: f64) -> Self {
        self.segments.push((length, 0.0));
        self
    }

    pub fn ramp(mut self, length: f64, grade: f64) -> Self {
        self.segments.push((length, grade));
        self
    }

    /// A symmetric hill: up at `grade` for `half` metres then down for `half` metres
    /// (a valley when `grade` < 0).
    pub fn hill(self, half: f64, grade: f64) -> Self {
        self.ramp(half, grade).ramp(half, -grade)
    }

    /// `n` hills separated by level stretches of `gap` metres.
    pub fn hills(mut self, n: usize, half: f64, grade: f64, gap: f64) -> Self {
        for _ in 0..n {
            self = self.hill(half, grade).flat(gap);
        }
        self
    }

    pub fn build(&self) -> Road {
        let mut s = Vec::new();
        let mut grade = Vec::new();
        let mut pos = 0.0;
        for &(len, g) in &self.segments {
            let n = (len / self.ds).round().max(1.0) as usize;
            for _ in 0..n {
                s.push(pos);
                grade.push(g);
                pos += self.ds;
            }
        }
        if s.is_empty() {
            s.push(0.0);
            grade.push(0.0);
        }
        Road::from_bins(&self.name, s, grade).expect("builder produces valid bins")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The guessed bin is the searched one on equal, uneven and very uneven bins, before, on,
    /// between and past the bin starts.
    #[test]
    fn the_guessed_bin_is_the_searched_bin() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for spread in [0.0, 0.3, 0.99] {
            let mut starts = vec![-50.0];
            for _ in 0..300 {
                let len = if rng.gen_bool(0.02) { 500.0 } else { 10.0 };
                let len = len * (1.0 + spread * rng.gen_range(-1.0..1.0));
                starts.push(starts[starts.len() - 1] + len);
            }
            let road = Road::from_bins("r", starts.clone(), vec![0.0; starts.len()]).unwrap();
            let searched = |s: f64| {
                if s <= starts[0] {
                    0
                } else {
                    starts.partition_point(|&x| x <= s).saturating_sub(1)
                }
            };
            let (lo, hi) = (starts[0] - 100.0, starts[starts.len() - 1] + 100.0);
            let mut queries: Vec<f64> = (0..5000).map(|_| rng.gen_range(lo..hi)).collect();
            queries.extend(starts.iter().copied());
            queries.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
            for s in queries {
                assert_eq!(road.bin(s), searched(s), "spread {spread}, s = {s}");
            }
        }
    }

    #[test]
    fn a_byte_order_mark_before_the_header_is_accepted() {
        let text = "\u{feff}s_m,grade\n0,0.01\n10,0.02\n";
        let road = Road::parse_csv(text, Path::new("bom.csv"), "bom").unwrap();
        assert!(
            (road.grade(5.0) - 0.015).abs() < 0.006,
            "{}",
            road.grade(5.0)
        );
        // Anywhere else it is still a bad field.
        let inner = "s_m,grade\n0,\u{feff}0.01\n";
        assert!(Road::parse_csv(inner, Path::new("x.csv"), "x").is_err());
    }

    #[test]
    fn a_repeated_road_is_the_profile_again_after_each_period() {
        let road = RoadBuilder::new("t", 10.0)
            .flat(100.0)
            .ramp(200.0, 0.02)
            .ramp(50.0, -0.01)
            .build();
        let period = road.length();
        let rep = road.repeated(2.5 * period);
        assert_eq!(rep.len(), 3 * road.len());
        assert_eq!(rep.end(), road.start() + 3.0 * period);
        let rise = road.elevation(road.end()) - road.elevation(road.start());
        for k in 0..3 {
            for x in [0.0, 55.0, 150.0, 305.0, 349.0] {
                let s = road.start() + x;
                let sk = s + k as f64 * period;
                assert_eq!(rep.grade(sk), road.grade(s), "copy {k} at {x} m");
                let dz = rep.elevation(sk) - road.elevation(s) - k as f64 * rise;
                assert!(dz.abs() < 1e-9, "copy {k} at {x} m: elevation off by {dz}");
            }
        }
        // A road already long enough stays one copy.
        assert_eq!(road.repeated(period).len(), road.len());
    }

    #[test]
    fn slopes_along_a_path_are_the_slopes_at_each_point() {
        let road = RoadBuilder::new("r", 10.0)
            .flat(100.0)
            .ramp(55.0, 0.03)
            .ramp(40.0, -0.05)
            .build();
        let positions: Vec<f64> = (0..40).map(|k| -20.0 + k as f64 * 7.5).collect();
        let along = road.slopes_along(positions.iter().copied());
        for (s, slope) in positions.iter().zip(&along) {
            assert_eq!(*slope, road.slope(*s), "at {s} m");
            assert_eq!(slope.angle, road.grade(*s).atan());
        }
    }

    #[test]
    fn elevation_integrates_grade() {
        let road = RoadBuilder::new("t", 10.0)
            .flat(100.0)
            .ramp(200.0, 0.02)
            .build();
        assert!((road.elevation(100.0)).abs() < 1e-12);
        assert!((road.elevation(300.0) - 4.0).abs() < 1e-9);
        assert!((road.elevation(200.0) - 2.0).abs() < 1e-9);
        assert!((road.angle(150.0) - 0.02f64.atan()).abs() < 1e-15);
        assert!((road.mean_grade(100.0, 300.0) - 0.02).abs() < 1e-12);
        assert_eq!(road.end(), 300.0);
    }

    #[test]
    fn bad_rows_name_the_line() {
        let p = Path::new("x.csv");
        let e = Road::parse_csv("# c\ns_m,grade\n0,0.1\n10,nan\n", p, "x").unwrap_err();
        assert!(e.to_string().contains("x.csv:4"), "{e}");
        let e = Road::parse_csv("s_m,grade\n0,0.1\n0,0.1\n", p, "x").unwrap_err();
        assert!(e.to_string().contains("x.csv:3"), "{e}");
        let e = Road::parse_csv("s,grade\n0,0.1\n", p, "x").unwrap_err();
        assert!(e.to_string().contains("s_m"), "{e}");
        let e = Road::parse_csv("s_m,grade\n0,abc\n10,0\n", p, "x").unwrap_err();
        assert!(e.to_string().contains("x.csv:2"), "{e}");
    }
}
