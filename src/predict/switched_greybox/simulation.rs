//! Prediction: the switched model simulated along the road map in distance steps, and the
//! current state (noise-reduced speed, coasting or not) it starts from.

use super::start_rule::{affine_lead_s, predicted_dip};
use super::{GreyboxModel, Sample, StartRule, SwitchedGreybox};
use crate::predict::{Horizon, Trajectory};
use crate::sysid::stats::LsLine;

/// Road looked at behind and ahead of the prediction's own reach [m]: a downhill's coast window
/// can start this far before its peak (a 2.5 km descent at v_CC).
const WINDOW_REACH_M: f64 = 2500.0;
/// Below this fraction of v_CC the leader is not cruising (traffic, stops): no model prediction.
const MIN_CRUISING_FRACTION: f64 = 0.4;
/// Road simulated beyond the horizon at the fastest speed [m], so that the time grid is covered.
const EXTRA_LENGTH_M: f64 = 100.0;
/// Samples of the recent acceleration that tells coasting from the full-load recovery (8 s: the
/// slope's noise is sigma / sqrt(sum (t - mean t)^2) = sigma / 6.5 s^-1).
const COAST_DETECT_SAMPLES: usize = 8;

impl SwitchedGreybox {
    /// Predicted speed on a distance grid from `(s0, v0)` over at least `length_m`:
    /// returns (positions, speeds).
    pub(super) fn simulate(
        &self,
        m: &GreyboxModel,
        s0: f64,
        v0: f64,
        length_m: f64,
        coasting: bool,
    ) -> (Vec<f64>, Vec<f64>) {
        let ds = self.config.ds_m;
        let coast = m.coast.expect("simulate needs a coast model");
        let drive = m.drive;
        let k0 = self.cell(s0);
        let back = (WINDOW_REACH_M / ds) as usize;
        let ahead = (WINDOW_REACH_M / ds) as usize;
        let steps = (length_m / ds).ceil() as usize + 1;
        let lo = k0.saturating_sub(back);
        let hi = k0 + steps + ahead;
        let angle = |k: usize| self.cell_angle(k);
        // Until an uphill has shown the full-load acceleration, assume none beyond holding the
        // speed (as constant speed would): an unlearned recovery is a guess, often a bad one.
        let a_max = |k: usize, v: f64| match drive {
            Some(d) => d.accel(angle(k), v),
            None if v < m.v_cc => 0.0,
            None => f64::INFINITY,
        };
        let vcc2 = m.v_cc * m.v_cc;
        let vdhsc2 = m.v_dhsc * m.v_dhsc;
        // The speed of a squared speed. Most steps hold v_CC or v_DHSC, whose squares give them
        // back exactly (sqrt(fl(x^2)) = x in binary floating point), so the square root, a long
        // latency on these loops' serial chains, is needed only in between.
        let speed = |e: f64| {
            if e == vcc2 {
                m.v_cc
            } else if e == vdhsc2 {
                m.v_dhsc
            } else {
                e.sqrt()
            }
        };

        // Forced-coast windows [start cell, peak cell] from the CC reference and the start rule.
        let mut windows: Vec<(usize, usize)> = Vec::new();
        if m.rule != StartRule::None {
            let mut e = vcc2;
            let mut k = lo;
            let mut prev_end = lo;
            while k < hi {
                let v = speed(e);
                let ac = coast.accel(angle(k), v);
                if e <= vcc2 + 1e-9 && ac > 0.0 {
                    // A downhill bump starts here (at v_CC, or below it after a climb): integrate
                    // free coasting to its peak (`w`). The bump ends where the speed the truck
                    // really carries on (`carried`) is back at v_CC: DHSC brakes the excess above
                    // v_DHSC away, else one long descent would swallow the next downhill, and its
                    // coast, into its tail.
                    let (mut w, mut carried, mut w_max, mut kp) = (0.0f64, 0.0f64, 0.0f64, k);
                    let mut j = k;
                    while j < hi + ahead {
                        let dw = 2.0 * coast.accel(angle(j), m.v_cc) * ds;
                        w += dw;
                        carried = (carried + dw).min(vdhsc2 - vcc2);
                        if w > w_max {
                            w_max = w;
                            kp = j;
                        }
                        if carried < 0.0 {
                            break;
                        }
                        j += 1;
                    }
                    let gain = 0.5 * w_max;
                    let (slope, height) = {
                        let (sa, sp) = self.cell_span(k, kp);
                        (
                            self.path_angle(sa, sp),
                            self.road.elevation(sa) - self.road.elevation(sp),
                        )
                    };
                    let dip = predicted_dip(m.rule, m, gain, slope, height, &coast);
                    if dip > m.band {
                        let vd = (m.v_cc - dip).max(1.0);
                        // Coasting has to lose this much more than a climb already took
                        // (negative: start earlier; else coast from the crest on).
                        let target = 0.5 * (vd * vd - e);
                        let mut acc = 0.0;
                        let mut ks = k;
                        match m.rule {
                            StartRule::AffineStartTime { c } => {
                                let lead = affine_lead_s(c, slope, height, m.max_lead_s);
                                let cells = (lead * (m.v_cc - 0.5 * dip) / ds) as usize;
                                ks = k.saturating_sub(cells).max(prev_end);
                            }
                            _ => {
                                while ks > prev_end && acc > target {
                                    ks -= 1;
                                    acc += coast.accel(angle(ks), m.v_cc) * ds;
                                }
                            }
                        }
                        windows.push((ks, kp));
                        // Coasting for the next downhill may not start before this peak.
                        prev_end = kp;
                    }
                    k = j.max(k + 1);
                    e = vcc2;
                    continue;
                }
                let up = e + 2.0 * a_max(k, v) * ds;
                let down = e + 2.0 * ac * ds;
                e = vcc2.clamp(down.min(up), up.max(down)).min(vdhsc2);
                k += 1;
            }
        }

        // A leader seen coasting now keeps coasting until the downhill ahead has lifted it above
        // v_CC and it peaks (or the coast turns out pointless within reach).
        if coasting && m.rule != StartRule::None {
            if let Some(w) = windows.iter_mut().find(|w| w.1 >= k0) {
                if w.0 > k0 && w.0 - k0 <= ahead {
                    w.0 = k0;
                }
            }
            if !windows.iter().any(|w| w.0 <= k0 && w.1 >= k0) {
                let floor2 = (m.v_cc - m.max_dip).max(1.0).powi(2);
                let (mut e, mut risen, mut best) = (v0 * v0, false, (f64::NEG_INFINITY, k0));
                for k in k0..k0 + ahead {
                    e = (e + 2.0 * coast.accel(angle(k), e.sqrt()) * ds).max(floor2);
                    if e > vcc2 {
                        risen = true;
                        if e > best.0 {
                            best = (e, k);
                        }
                    } else if risen {
                        break;
                    }
                }
                if risen {
                    let at = windows.partition_point(|w| w.1 < k0);
                    windows.insert(at, (k0, best.1));
                }
            }
        }

        // Forward simulation from the current state.
        let mut pos = Vec::with_capacity(steps + 1);
        let mut vel = Vec::with_capacity(steps + 1);
        let mut v = v0.max(0.5);
        pos.push(s0);
        vel.push(v);
        let mut w_idx = 0;
        let mut s = s0;
        for k in k0..k0 + steps {
            let (_, cell_end) = self.cell_span(k, k);
            let step = (cell_end - s).max(1e-3);
            while w_idx < windows.len() && windows[w_idx].1 < k {
                w_idx += 1;
            }
            let forced = w_idx < windows.len() && windows[w_idx].0 <= k;
            let e = v * v;
            let ac = coast.accel(angle(k), v);
            let down = e + 2.0 * ac * step;
            let mut e_next = if forced {
                // The engine holds the floor speed while coasting.
                let floor = (m.v_cc - m.max_dip).max(1.0);
                down.max(floor * floor).min(e.max(down))
            } else {
                let up = e + 2.0 * a_max(k, v) * step;
                vcc2.clamp(down.min(up), up.max(down))
            };
            // DHSC holds v_DHSC (never pushes a faster truck up to it).
            e_next = e_next.min(vdhsc2.max(e));
            v = speed(e_next.max(0.25));
            s = cell_end;
            pos.push(s);
            vel.push(v);
        }
        (pos, vel)
    }

    /// The switched model's prediction, trusted or not (None without a usable model).
    pub(super) fn model_prediction(&self, horizon: &Horizon) -> Option<Trajectory> {
        let (t0, s0, v0) = self.current_speed()?;
        let m = self.model.filter(|m| m.coast.is_some())?;
        // Far below the set speed the leader is not cruising (traffic, stops): keep it simple.
        if v0 < MIN_CRUISING_FRACTION * m.v_cc {
            return None;
        }
        let length = horizon.length_s * m.v_dhsc.max(v0) + EXTRA_LENGTH_M;
        let coasting = self.coasting_now(&m, v0);
        let (pos, vel) = self.simulate(&m, s0, v0, length, coasting);
        // Times by integrating the predicted speed (constant acceleration per step).
        let mut times = Vec::with_capacity(pos.len());
        let mut t = t0;
        times.push(t);
        for i in 1..pos.len() {
            t += 2.0 * (pos[i] - pos[i - 1]) / (vel[i] + vel[i - 1]);
            times.push(t);
        }
        let n = horizon.points();
        let mut out = Trajectory {
            t: Vec::with_capacity(n),
            s: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            std: None,
        };
        let mut j = 0;
        for k in 0..n {
            let tk = t0 + k as f64 * horizon.dt;
            while j + 2 < times.len() && times[j + 1] < tk {
                j += 1;
            }
            let (ta, tb) = (times[j], times[j + 1]);
            let (va, vb) = (vel[j], vel[j + 1]);
            let tau = (tk - ta).clamp(0.0, tb - ta);
            // Constant acceleration within the step.
            let acc = (vb - va) / (tb - ta).max(1e-9);
            out.t.push(tk);
            out.v.push(va + acc * tau);
            out.s.push(pos[j] + va * tau + 0.5 * acc * tau * tau);
        }
        Some(out)
    }

    /// Whether the leader is coasting now: below the cruise band, its recent acceleration
    /// matches the coast model better than the full-load recovery CC would show.
    fn coasting_now(&self, m: &GreyboxModel, v0: f64) -> bool {
        const N: usize = COAST_DETECT_SAMPLES;
        let (Some(coast), n) = (m.coast, self.history.len()) else {
            return false;
        };
        if n < N || v0 > m.v_cc - m.band {
            return false;
        }
        let pts: Vec<&Sample> = self.history.iter().skip(n - N).collect();
        let Some(line) = LsLine::fit(pts.iter().map(|q| (q.t, q.v))) else {
            return false;
        };
        let Some(a_obs) = line.slope() else {
            return false;
        };
        let alpha = pts.iter().map(|q| q.alpha).sum::<f64>() / N as f64;
        let a_coast = coast.accel(alpha, v0);
        let a_drive = m.drive.map_or(f64::INFINITY, |d| d.accel(alpha, v0));
        // A climb at full load also decelerates; only a clearly separable coast counts.
        let slope_std = self.noise_std / line.sxx.sqrt();
        (a_obs - a_coast).abs() < 3.0 * slope_std
            && (a_obs - a_coast).abs() < 0.5 * (a_obs - a_drive).abs()
            && a_drive - a_coast > 6.0 * slope_std
    }

    /// Current speed with the radar noise reduced: local linear fit over the last samples.
    pub(super) fn current_speed(&self) -> Option<(f64, f64, f64)> {
        let last = self.history.back()?;
        let v = crate::predict::current_speed(self.history.iter().map(|q| (q.t, q.v)))?;
        Some((last.t, last.s, v))
    }
}

#[cfg(test)]
mod tests {
    use super::super::ModeModel;
    use super::*;
    use crate::predict::Predictor;
    use crate::road::RoadBuilder;
    use std::sync::Arc;

    const COAST: ModeModel = ModeModel {
        c0: -0.05,
        c1: -9.3,
        cp: 0.0,
    };
    const DRIVE: ModeModel = ModeModel {
        c0: 0.2,
        c1: -9.3,
        cp: 0.0,
    };

    /// A predictor on `road` that has seen a steady `v0` for 10 s and holds `rule`.
    fn predictor(road: crate::road::Road, v0: f64, rule: StartRule) -> SwitchedGreybox {
        let mut p = SwitchedGreybox::new(Arc::new(road));
        for k in 0..10 {
            let t = k as f64;
            p.history.push_back(Sample {
                t,
                s: 1000.0 + v0 * t,
                v: v0,
                alpha: 0.0,
            });
        }
        p.model = Some(GreyboxModel {
            v_cc: 22.0,
            v_dhsc: 23.5,
            band: 0.12,
            coast: Some(COAST),
            drive: Some(DRIVE),
            rule,
            max_dip: 1.5,
            max_lead_s: 60.0,
        });
        p
    }

    #[test]
    fn a_squared_speed_gives_the_speed_back_exactly() {
        // `simulate` relies on this to skip square roots at v_CC and v_DHSC.
        let mut x = 0.5f64;
        while x < 60.0 {
            assert_eq!((x * x).sqrt(), x, "{x}");
            x = x * 1.000_123_4 + 1e-7;
        }
    }

    #[test]
    fn on_level_road_the_speed_returns_to_v_cc_at_full_load_and_stays_there() {
        let road = RoadBuilder::new("flat", 10.0).flat(20_000.0).build();
        let p = predictor(road, 21.0, StartRule::None);
        let h = Horizon::default();
        let tr = p.model_prediction(&h).unwrap();
        // Constant full-load acceleration: 1 m/s below v_CC takes 1 / 0.2 = 5 s.
        assert!(
            (tr.speed_at(9.0 + 2.5) - 21.5).abs() < 1e-3,
            "{:?}",
            &tr.v[..8]
        );
        for k in 7..tr.len() {
            assert!((tr.v[k] - 22.0).abs() < 1e-9, "{k}: {}", tr.v[k]);
        }
        // Positions are the integral of the predicted speed: the trapezoid over 1 s is exact
        // at constant acceleration and off by at most a dt^2 / 8 where it changes.
        for k in 1..tr.len() {
            let ds = 0.5 * (tr.v[k] + tr.v[k - 1]) * (tr.t[k] - tr.t[k - 1]);
            assert!((tr.s[k] - tr.s[k - 1] - ds).abs() < DRIVE.c0 / 8.0, "{k}");
        }
    }

    #[test]
    fn dhsc_holds_v_dhsc_on_a_long_downhill() {
        // 10 km at -3 %: coasting alone would accelerate at 9.3 * 0.03 - 0.05 = 0.23 m/s^2.
        let road = RoadBuilder::new("down", 10.0)
            .flat(1400.0)
            .ramp(10_000.0, -0.03)
            .flat(5000.0)
            .build();
        let p = predictor(road, 22.0, StartRule::None);
        let tr = p.model_prediction(&Horizon::default()).unwrap();
        let v_max = tr.v.iter().copied().fold(0.0, f64::max);
        assert!((v_max - 23.5).abs() < 1e-9, "{v_max}");
        // It gets there: 150 s on the downhill is far longer than the 7 s the rise takes.
        assert!(tr.v.iter().filter(|&&v| (v - 23.5).abs() < 1e-9).count() > 100);
    }

    #[test]
    fn a_look_ahead_leader_coasts_into_a_dip_before_a_downhill_that_cc_would_brake_on() {
        let road = RoadBuilder::new("down", 10.0)
            .flat(3000.0)
            .ramp(3000.0, -0.03)
            .flat(6000.0)
            .build();
        let cc = predictor(road.clone(), 22.0, StartRule::None);
        let lacc = predictor(road, 22.0, StartRule::Symmetric);
        let h = Horizon::default();
        let (a, b) = (
            cc.model_prediction(&h).unwrap(),
            lacc.model_prediction(&h).unwrap(),
        );
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        // CC holds v_CC until the downhill; the LACC dips below it first (5.3.4), by at most
        // the span v_DHSC - v_CC of the symmetric rule.
        assert!(min(&a.v) > 22.0 - 1e-9);
        assert!(
            min(&b.v) < 22.0 - 0.5 && min(&b.v) > 22.0 - 1.5 - 1e-9,
            "{}",
            min(&b.v)
        );
        assert!(!lacc.is_trained() || lacc.predict(&h).len() == h.points());
    }
}
