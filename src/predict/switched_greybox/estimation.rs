//! Estimation: the set speeds from the speed histograms, the radar noise level, and the
//! segmentation of the settled history into coast and full-load drive segments, pooled into the
//! affine acceleration models (5.9) of each mode.

use std::collections::VecDeque;

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use super::start_rule::DownhillEvent;
use super::{push_capped, GreyboxModel, Sample, StartRule, SwitchedGreybox, HIST_BIN};
use crate::sysid::stats::{self, moving_average};
use crate::units::G;

/// Samples of all speeds needed before their histogram mode stands in for v_CC.
const ALL_SPEEDS_MIN_SAMPLES: f64 = 300.0;
/// Level-road samples needed before their histogram mode gives v_CC.
const LEVEL_MIN_SAMPLES: f64 = 60.0;
/// How far an LACC scatters its speed around v_CC on level road while it prepares for or
/// leaves a hill (coasting tails, pre-acceleration) [m/s].
const LACC_SCATTER: f64 = 0.25;
/// Lowest speed that can be a set speed [m/s] (18 km/h): slower samples are stops and traffic.
const MIN_SET_SPEED: f64 = 5.0;
/// Samples a segment needs before its fit counts: (5.9) has three unknowns besides the free
/// initial speed, and the noise needs twice that to average out.
const MIN_SEGMENT_SAMPLES: usize = 6;
/// Pooled samples a mode model needs (two segments' worth).
const MIN_MODE_SAMPLES: usize = 2 * MIN_SEGMENT_SAMPLES;
/// Speed range the drive segments must span before the constant-power term `cp / v` is fitted
/// [m/s]: over a narrower range `1 / v` is collinear with the constant term.
const POWER_TERM_MIN_SPEED_RANGE: f64 = 3.0;
/// Smoothing of the segmentation: a 5-sample moving average (radar noise / sqrt 5).
const SEGMENT_SMOOTH_HALF: usize = 2;
/// Smallest half width of the cruising band [m/s]: a CC's own tracking error about v_CC.
const MIN_BAND: f64 = 0.12;
/// Samples the speed must be back in the band before a profile counts as finished.
const SETTLE_SAMPLES: usize = 15;
/// Longest gap between a dip and the following rise for both to be one LACC profile [s]
/// (the leader's coast ends at the dip, the downhill's pull begins within seconds).
const DIP_TO_RISE_MAX_GAP_S: f64 = 20.0;
/// Grade coefficients a truck can have [m/s^2 per rad]: `-g * m / m_tot`, the rotating inertia
/// adding at most a few tens of percent to the mass (as [`SegmentFit::plausible`] checks per
/// segment).
const GRAVITY_COEFFICIENTS: std::ops::RangeInclusive<f64> = -1.5 * G..=-0.5 * G;
/// Share of the climbing samples at v_CC whose grade the leader is taken to hold at full load.
const HELD_QUANTILE: f64 = 0.9;
/// The grade coefficient a pooled fit falls back to: a loaded truck's rotating parts add about
/// 5 % to its mass.
const PINNED_GRAVITY: f64 = -G / 1.05;

/// Within-segment centred least-squares statistics for the regressors (int alpha, t, int 1/v):
/// every segment has its own free initial speed, so only centred sums are pooled.
#[derive(Debug, Clone, Copy)]
pub(super) struct SegmentFit {
    sxx: Matrix3<f64>,
    sxy: Vector3<f64>,
    n: usize,
    /// Speed range covered (for the constant-power term's identifiability).
    v_min: f64,
    v_max: f64,
}

impl SegmentFit {
    fn from_samples(samples: &[Sample]) -> Option<SegmentFit> {
        if samples.len() < MIN_SEGMENT_SAMPLES {
            return None;
        }
        let mut xs = Vec::with_capacity(samples.len());
        let (mut int_a, mut int_t, mut int_p) = (0.0, 0.0, 0.0);
        for (i, q) in samples.iter().enumerate() {
            if i > 0 {
                let p = &samples[i - 1];
                let dt = q.t - p.t;
                int_a += q.alpha * dt;
                int_t += dt;
                int_p += dt * 0.5 * (1.0 / p.v.max(1.0) + 1.0 / q.v.max(1.0));
            }
            xs.push((Vector3::new(int_a, int_t, int_p), q.v));
        }
        let n = xs.len() as f64;
        let mx = xs.iter().fold(Vector3::zeros(), |a, (x, _)| a + x) / n;
        let my = xs.iter().map(|(_, y)| y).sum::<f64>() / n;
        let mut sxx = Matrix3::zeros();
        let mut sxy = Vector3::zeros();
        for (x, y) in &xs {
            let d = x - mx;
            sxx += d * d.transpose();
            sxy += d * (y - my);
        }
        let (v_min, v_max) = samples
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                (a.min(q.v), b.max(q.v))
            });
        Some(SegmentFit {
            sxx,
            sxy,
            n: samples.len(),
            v_min,
            v_max,
        })
    }
}

impl SegmentFit {
    /// Whether the segment alone gives a gravity coefficient a truck can have: the road angle
    /// enters as `-g * m / m_tot` with rotating inertia adding at most a few tens of percent to
    /// the mass. Segments too short to pin the coefficient down are kept.
    fn plausible(&self, noise_std: f64) -> bool {
        let m = Matrix2::new(
            self.sxx[(0, 0)],
            self.sxx[(0, 1)],
            self.sxx[(1, 0)],
            self.sxx[(1, 1)],
        );
        let Some(inv) = m.try_inverse() else {
            return true;
        };
        let c1 = (inv * Vector2::new(self.sxy[0], self.sxy[1]))[0];
        let c1_std = noise_std * inv[(0, 0)].max(0.0).sqrt();
        c1_std > 0.25 * G || GRAVITY_COEFFICIENTS.contains(&c1)
    }
}

/// Acceleration model of one operating mode: `a = c0 + c1 * alpha + cp / v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeModel {
    pub c0: f64,
    pub c1: f64,
    pub cp: f64,
}

impl ModeModel {
    #[inline]
    pub fn accel(&self, alpha: f64, v: f64) -> f64 {
        // Most models have no power term: skipping its division (0 / v adds nothing) takes it
        // off the prediction's serial chain of steps.
        if self.cp == 0.0 {
            self.c0 + self.c1 * alpha
        } else {
            self.c0 + self.c1 * alpha + self.cp / v.max(1.0)
        }
    }

    /// Pools segments; `power_term` allows the constant-power term when the data identify it.
    fn fit(segments: &VecDeque<SegmentFit>, power_term: bool) -> Option<ModeModel> {
        let mut sxx = Matrix3::zeros();
        let mut sxy = Vector3::zeros();
        let (mut n, mut v_lo, mut v_hi) = (0, f64::INFINITY, f64::NEG_INFINITY);
        for f in segments {
            sxx += f.sxx;
            sxy += f.sxy;
            n += f.n;
            v_lo = v_lo.min(f.v_min);
            v_hi = v_hi.max(f.v_max);
        }
        if n < MIN_MODE_SAMPLES {
            return None;
        }
        let two = |sxx: &Matrix3<f64>, sxy: &Vector3<f64>| -> Option<ModeModel> {
            let m = Matrix2::new(sxx[(0, 0)], sxx[(0, 1)], sxx[(1, 0)], sxx[(1, 1)]);
            let th = m.try_inverse()? * Vector2::new(sxy[0], sxy[1]);
            (th[0] < 0.0).then_some(ModeModel {
                c0: th[1],
                c1: th[0],
                cp: 0.0,
            })
        };
        // The power term is only identifiable when the speed varied a lot (long climbs).
        let with_power = power_term && v_hi - v_lo > POWER_TERM_MIN_SPEED_RANGE;
        let free = with_power
            .then(|| sxx.try_inverse().map(|inv| inv * sxy))
            .flatten()
            .filter(|th| th[0] < 0.0 && th[2] > 0.0)
            .map(|th| ModeModel {
                c0: th[1],
                c1: th[0],
                cp: th[2],
            })
            .or_else(|| two(&sxx, &sxy));
        match free {
            Some(m) if GRAVITY_COEFFICIENTS.contains(&m.c1) => Some(m),
            _ => Self::fit_with_gravity(&sxx, &sxy, with_power),
        }
    }

    /// The fit with the grade coefficient held at [`PINNED_GRAVITY`], for pooled segments whose
    /// free fit gives one no truck can have: where the segments barely vary the grade (a 40 t
    /// truck at 76.5 km/h rarely runs at full load), the offset and the grade term trade
    /// against each other. A full-load model fitted freely there had c1 = -2.5 m/s^2 and a
    /// truck decelerating at full load on level road, so the grey box predicted a 4 m/s slowdown
    /// up every 1 % climb its leader took at cruise speed (zoo-like LACC leader, 40 t, 76.5 / 81.5
    /// km/h, long-haul road: self-check distrusted it for most of the trip).
    fn fit_with_gravity(
        sxx: &Matrix3<f64>,
        sxy: &Vector3<f64>,
        with_power: bool,
    ) -> Option<ModeModel> {
        let c1 = PINNED_GRAVITY;
        // Residual regression of v - c1 * int(alpha) on int(t) (and int(1/v)).
        let rhs = |i: usize| sxy[i] - c1 * sxx[(i, 0)];
        if with_power {
            let m = Matrix2::new(sxx[(1, 1)], sxx[(1, 2)], sxx[(2, 1)], sxx[(2, 2)]);
            if let Some(th) = m
                .try_inverse()
                .map(|inv| inv * Vector2::new(rhs(1), rhs(2)))
            {
                if th[1] > 0.0 {
                    return Some(ModeModel {
                        c0: th[0],
                        c1,
                        cp: th[1],
                    });
                }
            }
        }
        (sxx[(1, 1)] > 0.0).then(|| ModeModel {
            c0: rhs(1) / sxx[(1, 1)],
            c1,
            cp: 0.0,
        })
    }
}

impl SwitchedGreybox {
    /// The set speeds from the histograms; `None` until enough speeds have been seen.
    fn histogram_mode(&self) -> Option<(f64, f64)> {
        // Smooth over the noise so that the mode is not a noise spike.
        let half = ((self.noise_std / HIST_BIN).round() as usize).clamp(1, 10);
        let level_total = self.histogram.total();
        let all_total = self.speed_histogram.total();
        // Level-road speeds give the sharpest mode; on a hilly start they may be too few for a
        // while, and then the mode of all speeds (section 5.3.1's histogram) stands in.
        let h = if level_total >= LEVEL_MIN_SAMPLES {
            &self.histogram
        } else if all_total >= ALL_SPEEDS_MIN_SAMPLES {
            &self.speed_histogram
        } else {
            return None;
        };
        // Kernel mode: a Gaussian kernel as wide as the radar noise and the LACC's own scatter
        // around v_CC (coasting tails, pre-acceleration: a few tenths of a m/s) together. A
        // narrower one locks onto the cluster of a single slow drift below v_CC.
        let kernel_std = LACC_SCATTER.hypot(self.noise_std);
        let v_cc = h.kernel_mode(kernel_std, h.bin_of(MIN_SET_SPEED));

        // v_DHSC: a local maximum in the top 10 % of all speeds, else the highest speed seen.
        let all = &self.speed_histogram;
        let h = all.counts();
        let smooth: Vec<f64> = moving_average(h, half);
        let p90 = all.quantile_bin(0.9);
        let top = h.iter().rposition(|&c| c > 0.0).unwrap_or(p90);
        // 3 sigma above v_CC, the noise floored at a CC's own tracking error.
        let min_bin = p90.max(all.bin_of(v_cc + 3.0 * self.noise_std.max(0.05)));
        let mut best: Option<(usize, f64)> = None;
        for i in min_bin.max(1)..top.min(smooth.len() - 1) {
            let c = smooth[i];
            if c > smooth[i - 1] && c >= smooth[i + 1] && best.is_none_or(|b| c > b.1) {
                best = Some((i, c));
            }
        }
        let v_dhsc = match best {
            Some((i, _)) => all.value_at(i as f64 + 0.5),
            None => all.value_at(top as f64 + 1.0),
        };
        // DHSC above CC by at least the resolution of the estimate (two bins).
        Some((v_cc, v_dhsc.max(v_cc + 2.0 * HIST_BIN)))
    }

    fn estimate_noise(&mut self) {
        let n = self.history.len();
        if n < 20 {
            return;
        }
        let mut d2: Vec<f64> = (1..n - 1)
            .map(|i| {
                (self.history[i + 1].v - 2.0 * self.history[i].v + self.history[i - 1].v).abs()
            })
            .collect();
        let mid = d2.len() / 2;
        let med = *d2.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
        // For white noise, d2 ~ N(0, 6 sigma^2) and median |N(0,1)| = 0.6745.
        self.noise_std = (med / (0.6745 * 6f64.sqrt())).max(0.005);
    }

    /// Segments the settled part of the history into coast, drive and downhill-profile records.
    fn segment(&mut self, v_cc: f64, v_dhsc: f64, band: f64) {
        let n = self.history.len();
        if n < 30 {
            return;
        }
        let raw: Vec<Sample> = self.history.iter().copied().collect();
        let v: Vec<f64> = raw.iter().map(|q| q.v).collect();
        let vs = moving_average(&v, SEGMENT_SMOOTH_HALF);
        let state = |x: f64| -> i8 {
            if x > v_cc + band {
                1
            } else if x < v_cc - band {
                -1
            } else {
                0
            }
        };
        // Runs outside the band, as (sign, first, last) index.
        let mut runs: Vec<(i8, usize, usize)> = Vec::new();
        for (i, &x) in vs.iter().enumerate() {
            let st = state(x);
            if st == 0 {
                continue;
            }
            match runs.last_mut() {
                Some(r) if r.0 == st && r.2 + 1 == i => r.2 = i,
                _ => runs.push((st, i, i)),
            }
        }
        // A profile is settled once the speed has been back in the band for a while.
        let first_new = raw.partition_point(|q| q.t < self.committed_until);
        let mut last_committed_idx = None;
        let mut i = 0;
        while i < runs.len() {
            let (sign, a, b) = runs[i];
            // A run belongs to the commit its extreme lies in: a refit that moves v_CC moves the
            // band edges, and a long dip can then start before a committed noise crossing
            // (hilly20 seed 1: a 100 s coast into the 8.2 km descent was dropped that way and
            // its rise counted as a downhill without a dip).
            let extreme = if sign < 0 {
                (a..=b).min_by(|&x, &y| vs[x].total_cmp(&vs[y]))
            } else {
                (a..=b).max_by(|&x, &y| vs[x].total_cmp(&vs[y]))
            }
            .unwrap_or(a);
            if raw[extreme].t < self.committed_until {
                i += 1;
                continue;
            }
            // A dip followed by a rise within a short gap is one LACC profile.
            let next = runs.get(i + 1).copied();
            let dip_idx = (a..=b)
                .min_by(|&x, &y| vs[x].total_cmp(&vs[y]))
                .unwrap_or(a);
            // An LACC dip lies where the downhill begins to pull (negative angle), an uphill dip
            // on the climb.
            let joined = sign < 0
                && raw[dip_idx].alpha < 0.0
                && next.is_some_and(|(s2, a2, _)| {
                    s2 > 0 && raw[a2].t - raw[b].t <= DIP_TO_RISE_MAX_GAP_S
                });
            let end = if joined { next.unwrap().2 } else { b };
            if end + SETTLE_SAMPLES >= n {
                break; // not settled yet
            }
            if a == 0 {
                // Started before the history: not a whole profile, but no reason to wait.
                last_committed_idx = Some(end);
                i += if joined { 2 } else { 1 };
                continue;
            }
            if sign > 0 || joined {
                let (ra, rb) = if joined {
                    (next.unwrap().1, next.unwrap().2)
                } else {
                    (a, b)
                };
                let peak_idx = (ra..=rb)
                    .max_by(|&x, &y| vs[x].total_cmp(&vs[y]))
                    .unwrap_or(ra);
                // Coasting: from the dip (or where the speed left v_CC) to the peak or DHSC.
                let fit_start = if joined {
                    // A deep dip can have a flat bottom where the engine holds the floor speed
                    // (fuel again, not coasting): the coast fit starts where the speed leaves it.
                    // The noisy minimum lands anywhere on that floor.
                    let tol = 2.5 * self.noise_std / smoothed_samples().sqrt();
                    (dip_idx..=b)
                        .rev()
                        .find(|&k| vs[k] <= vs[dip_idx] + tol)
                        .unwrap_or(dip_idx)
                } else {
                    // Back to where the speed left the band.
                    let mut k = a;
                    while k > first_new && vs[k - 1] > v_cc + 0.5 * band {
                        k -= 1;
                    }
                    k
                };
                let dhsc_idx = (fit_start..=peak_idx)
                    .find(|&k| vs[k] > v_dhsc - band)
                    .unwrap_or(peak_idx);
                // The pattern itself is the evidence of look-ahead (a dip right before a
                // downhill's peak, or a peak without one), whether or not the coast fits.
                if joined {
                    self.lacc_votes.0 += 1;
                } else {
                    self.lacc_votes.1 += 1;
                }
                let fit = SegmentFit::from_samples(&raw[fit_start..=dhsc_idx]);
                if !fit.is_some_and(|f| f.plausible(self.noise_std)) {
                    // Not coasting after all (e.g. an engine-driven speed-up before a climb).
                    last_committed_idx = Some(end);
                    i += if joined { 2 } else { 1 };
                    continue;
                }
                push_capped(
                    &mut self.coast_segments,
                    fit.unwrap(),
                    self.config.max_segments,
                );
                // The profile, for the start rule.
                let (dip, lead_s) = if joined {
                    let mut k = a;
                    while k > 0 && vs[k - 1] < v_cc - 0.5 * band {
                        k -= 1;
                    }
                    ((v_cc - vs[dip_idx]).max(0.0), raw[dip_idx].t - raw[k].t)
                } else {
                    (0.0, 0.0)
                };
                let (s_d, s_p) = (raw[fit_start].s, raw[peak_idx].s);
                let event = DownhillEvent {
                    s_rise: s_d,
                    dip,
                    peak: vs[peak_idx],
                    lead_s,
                    mean_slope: self.path_angle(s_d, s_p),
                    height: self.road.elevation(s_d) - self.road.elevation(s_p),
                };
                push_capped(&mut self.events, event, self.config.max_segments);
            } else if raw[dip_idx].alpha > 0.0 {
                // An uphill dip: full load from where the speed left v_CC until it is back.
                if let Some(f) = SegmentFit::from_samples(&raw[a..=b]) {
                    if f.plausible(self.noise_std) {
                        push_capped(&mut self.drive_segments, f, self.config.max_segments);
                    }
                }
            }
            last_committed_idx = Some(end);
            i += if joined { 2 } else { 1 };
        }
        if let Some(k) = last_committed_idx {
            self.committed_until = raw[k].t + 1e-9;
        }
    }

    /// A full-load model from what the leader was seen to hold: v_CC up to the grade below
    /// which it spent [`HELD_QUANTILE`] of its climbing time at v_CC, and beyond it the
    /// speed lost to gravity (the pinned coefficient). Neither a truck that holds its speed up
    /// every climb (with that, the SUMO bench's followers spent 712 instead of 152 s below the
    /// safe distance, seed 1) nor one that slows on level road.
    fn held_climb_model(&self, v_cc: f64, band: f64) -> ModeModel {
        let climbing_at_cruise: Vec<f64> = self
            .history
            .iter()
            .filter(|q| q.alpha > 0.0 && (q.v - v_cc).abs() <= band)
            .map(|q| q.alpha)
            .collect();
        let held = stats::quantile(&climbing_at_cruise, HELD_QUANTILE).unwrap_or(0.0);
        ModeModel {
            c0: -PINNED_GRAVITY * held,
            c1: PINNED_GRAVITY,
            cp: 0.0,
        }
    }

    pub(super) fn refit(&mut self) {
        self.estimate_noise();
        let Some((v_cc, v_dhsc)) = self.histogram_mode() else {
            return;
        };
        // 4 sigma of the smoothed speed, and at least the CC's own tracking error.
        let band = (4.0 * self.noise_std / smoothed_samples().sqrt()).max(MIN_BAND);
        self.segment(v_cc, v_dhsc, band);
        let coast = ModeModel::fit(&self.coast_segments, false);
        // A truck seen cruising at v_CC on level road has traction to spare there at full
        // load; a drive model without it was fitted on segments that were not at full load
        // (a 40 t leader at 76.5 km/h seldom runs out of power, see `fit_with_gravity`) and
        // had it lose speed up every gentle climb: it is replaced by what the leader has shown.
        let drive = ModeModel::fit(&self.drive_segments, true).map(|d| {
            if d.accel(0.0, v_cc) > 0.0 {
                d
            } else {
                self.held_climb_model(v_cc, band)
            }
        });
        let mut model = GreyboxModel {
            v_cc,
            v_dhsc,
            band,
            coast,
            drive,
            rule: StartRule::Symmetric,
            max_dip: self
                .events
                .iter()
                .map(|e| e.dip)
                .fold(v_dhsc - v_cc, f64::max),
            max_lead_s: self.events.iter().map(|e| e.lead_s).fold(0.0, f64::max),
        };
        model.rule = self.choose_rule(&model);
        self.model = Some(model);
    }
}

/// Samples in the moving average of the segmentation (its noise is sigma / sqrt of this).
fn smoothed_samples() -> f64 {
    (2 * SEGMENT_SMOOTH_HALF + 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::road::RoadBuilder;
    use std::sync::Arc;

    /// Samples of a truck following `a = c0 + c1 alpha + cp / v` exactly (Euler at 1 s, as the
    /// regressors integrate), on the angle sequence `alpha`.
    fn drive(v0: f64, m: ModeModel, alpha: impl Iterator<Item = f64>) -> Vec<Sample> {
        let mut out = vec![Sample {
            t: 0.0,
            s: 0.0,
            v: v0,
            alpha: 0.0,
        }];
        for (k, a) in alpha.enumerate() {
            let p = out[k];
            out.push(Sample {
                t: p.t + 1.0,
                s: p.s + p.v,
                v: p.v + m.accel(a, p.v),
                alpha: a,
            });
        }
        out
    }

    /// One segment fit per sample run.
    fn segments(runs: &[Vec<Sample>]) -> VecDeque<SegmentFit> {
        runs.iter()
            .map(|s| SegmentFit::from_samples(s).unwrap())
            .collect()
    }

    fn angles(n: usize) -> impl Iterator<Item = f64> {
        (0..n).map(|k| -0.02 + 0.001 * (k % 30) as f64)
    }

    #[test]
    fn pooled_segments_recover_the_affine_coast_model_of_eq_5_9() {
        let coast = ModeModel {
            c0: -0.04,
            c1: -0.9 * G,
            cp: 0.0,
        };
        // Two segments with their own initial speeds: only the centred sums are pooled.
        let segs = segments(&[
            drive(21.0, coast, angles(40)),
            drive(23.0, coast, angles(25)),
        ]);
        let fit = ModeModel::fit(&segs, false).unwrap();
        assert!(
            (fit.c0 - coast.c0).abs() < 1e-9 && (fit.c1 - coast.c1).abs() < 1e-9,
            "{fit:?}"
        );
        assert_eq!(fit.cp, 0.0);
        // Fewer samples than a segment needs: no fit.
        assert!(
            SegmentFit::from_samples(&drive(21.0, coast, angles(MIN_SEGMENT_SAMPLES - 2)))
                .is_none()
        );
    }

    #[test]
    fn the_power_term_is_fitted_only_over_a_wide_enough_speed_range() {
        let drive_model = ModeModel {
            c0: -0.3,
            c1: -0.95 * G,
            cp: 6.0,
        };
        // A long climb of 2..4 % (a varying grade, else int(alpha) is collinear with t): the
        // speed falls from 22 m/s by well over the range needed.
        let grade = |k: usize| 0.03 + 0.01 * (k as f64 / 5.0).sin();
        let climb = drive(22.0, drive_model, (0..60).map(grade));
        assert!(climb[0].v - climb[60].v > POWER_TERM_MIN_SPEED_RANGE);
        let segs: VecDeque<SegmentFit> = [SegmentFit::from_samples(&climb).unwrap()].into();
        let fit = ModeModel::fit(&segs, true).unwrap();
        // The data take 1/v at the start of each 1 s step, the regressor the trapezoidal
        // int(1/v): an O(dv) mismatch that moves the coefficients by a few percent.
        let close = |a: f64, b: f64| (a - b).abs() < 0.05 * b.abs();
        assert!(
            close(fit.cp, 6.0) && close(fit.c1, drive_model.c1),
            "{fit:?}"
        );
        // A short climb spans too little speed: the two-term model.
        let short = drive(22.0, drive_model, (0..8).map(grade));
        let segs: VecDeque<SegmentFit> = [SegmentFit::from_samples(&short).unwrap()].into();
        assert!(ModeModel::fit(&segs, true).is_none_or(|f| f.cp == 0.0));
    }

    #[test]
    fn only_a_gravity_coefficient_a_truck_can_have_is_plausible() {
        let with_c1 = |c1: f64| {
            let m = ModeModel {
                c0: 0.0,
                c1,
                cp: 0.0,
            };
            SegmentFit::from_samples(&drive(22.0, m, angles(40))).unwrap()
        };
        // -g m / m_tot with rotating inertia: -0.5 g .. -1.5 g.
        assert!(with_c1(-0.9 * G).plausible(0.01));
        assert!(!with_c1(0.9 * G).plausible(0.01));
        assert!(!with_c1(-3.0 * G).plausible(0.01));
        // With noise too large to pin the coefficient down, the segment is kept.
        assert!(with_c1(0.9 * G).plausible(1e3));
    }

    #[test]
    fn a_pooled_fit_with_a_grade_coefficient_no_truck_has_falls_back_to_gravity() {
        // Speeds that follow a = 0.2 - 0.25 g alpha (what part-load recoveries over gentle
        // grades can look like): a truck's grade term is about -g / 1.05.
        let odd = ModeModel {
            c0: 0.2,
            c1: -0.25 * G,
            cp: 0.0,
        };
        let fit = ModeModel::fit(&segments(&[drive(20.0, odd, angles(40))]), false).unwrap();
        assert_eq!(fit.c1, PINNED_GRAVITY);
        // The offset is refitted around the pinned term: at the segment's mean grade (-0.0055)
        // the acceleration stays near what was observed (0.22 m/s^2; within 15 %: the grade and
        // the time regressors of a 40 s segment are correlated, so the offset moves a little).
        let alpha_mean = angles(40).sum::<f64>() / 40.0;
        let (a_fit, a_obs) = (fit.accel(alpha_mean, 20.0), odd.accel(alpha_mean, 20.0));
        assert!((a_fit - a_obs).abs() < 0.15 * a_obs, "{a_fit} vs {a_obs}");
        // A plausible free fit is kept as it is.
        let truck = ModeModel {
            c0: 0.2,
            c1: -0.9 * G,
            cp: 0.0,
        };
        let fit = ModeModel::fit(&segments(&[drive(20.0, truck, angles(40))]), false).unwrap();
        assert!((fit.c1 - truck.c1).abs() < 1e-9, "{fit:?}");
    }

    #[test]
    fn the_full_load_model_from_what_the_leader_held_loses_speed_only_up_steeper_climbs() {
        let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(50_000.0).build());
        let mut p = SwitchedGreybox::new(road);
        let v_cc = 21.0;
        // Cruising at v_CC on level road and on climbs of up to 1 %, and crawling at 18 m/s up
        // 3 % (not at v_CC: that says nothing about what it holds).
        for k in 0..1200 {
            let (v, alpha) = match k % 3 {
                0 => (v_cc, 0.0),
                1 => (v_cc, 0.01 * ((k / 3) % 10 + 1) as f64 / 10.0),
                _ => (18.0, 0.03),
            };
            p.history.push_back(Sample {
                t: k as f64,
                s: 20.0 * k as f64,
                v,
                alpha,
            });
        }
        let m = p.held_climb_model(v_cc, 0.2);
        // Traction to spare on level road, about none at the 90 % quantile of the held grades
        // (0.9-1 %), and beyond it gravity's share of each extra percent (-g / 1.05).
        assert!(m.accel(0.0, v_cc) > 0.08, "{m:?}");
        assert!(m.accel(0.0095, v_cc).abs() < 0.01, "{m:?}");
        let per_percent = m.accel(0.03, v_cc) - m.accel(0.02, v_cc);
        assert!((per_percent - PINNED_GRAVITY * 0.01).abs() < 1e-12, "{m:?}");
    }

    #[test]
    fn noise_estimate_from_second_differences_matches_white_noise() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let road = Arc::new(RoadBuilder::new("flat", 10.0).flat(50_000.0).build());
        let mut p = SwitchedGreybox::new(road);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.2).unwrap();
        for k in 0..1500 {
            // A slow ramp: its second differences vanish, only the noise is left.
            let t = k as f64;
            p.history.push_back(Sample {
                t,
                s: 22.0 * t,
                v: 20.0 + 0.01 * t + noise.sample(&mut rng),
                alpha: 0.0,
            });
        }
        p.estimate_noise();
        // The median of 1500 |d2| has a relative standard error of about 1.25 / sqrt(1500) = 3 %.
        assert!((p.noise_std - 0.2).abs() < 0.02, "{}", p.noise_std);
    }
}
