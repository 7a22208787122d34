//! A bounded store of observations resampled to a uniform time grid, for online identification.
//!
//! Observations may arrive at any rate; those within one grid step are averaged into one sample
//! (which also averages radar noise at high rates). At most `capacity` samples are kept (oldest
//! dropped), so memory stays bounded on arbitrarily long drives. A sample that does not directly
//! follow its predecessor (radar dropout, time jump) is flagged, so regressions never straddle gaps.

use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UniformSample {
    /// Grid time [s] (`index * dt`).
    pub t: f64,
    /// Mean position over the bin [m].
    pub s: f64,
    /// Mean speed over the bin [m/s].
    pub v: f64,
    /// Whether the previous stored sample is the previous grid point.
    pub continuous: bool,
}

#[derive(Debug, Clone, Default)]
struct Bin {
    index: i64,
    n: usize,
    s: f64,
    v: f64,
}

#[derive(Debug, Clone)]
pub struct UniformSamples {
    dt: f64,
    capacity: usize,
    samples: VecDeque<UniformSample>,
    open: Option<Bin>,
    last_closed: Option<i64>,
    closed_total: u64,
}

impl UniformSamples {
    pub fn new(dt: f64, capacity: usize) -> Self {
        assert!(
            dt > 0.0 && capacity > 0,
            "grid step and capacity must be positive"
        );
        UniformSamples {
            dt,
            capacity,
            samples: VecDeque::with_capacity(capacity.min(1 << 16)),
            open: None,
            last_closed: None,
            closed_total: 0,
        }
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Adds an observation; returns true when it closed a grid sample. Non-finite observations
    /// and observations older than the open bin are ignored.
    pub fn push(&mut self, t: f64, s: f64, v: f64) -> bool {
        if !(t.is_finite() && s.is_finite() && v.is_finite()) {
            return false;
        }
        let index = (t / self.dt).round() as i64;
        let mut closed = false;
        match &mut self.open {
            Some(bin) if bin.index == index => {
                bin.n += 1;
                bin.s += s;
                bin.v += v;
                return false;
            }
            Some(bin) if index < bin.index => return false,
            Some(_) => {
                self.close();
                closed = true;
            }
            None => {}
        }
        self.open = Some(Bin { index, n: 1, s, v });
        closed
    }

    fn close(&mut self) {
        let Some(bin) = self.open.take() else { return };
        let continuous = self.last_closed == Some(bin.index - 1);
        if self.samples.len() == self.capacity {
            self.samples.pop_front();
        }
        self.samples.push_back(UniformSample {
            t: bin.index as f64 * self.dt,
            s: bin.s / bin.n as f64,
            v: bin.v / bin.n as f64,
            continuous,
        });
        self.last_closed = Some(bin.index);
        self.closed_total += 1;
    }

    /// Closed samples, oldest first.
    pub fn samples(&self) -> &VecDeque<UniformSample> {
        &self.samples
    }

    /// The sample being accumulated (the most recent grid point), if any.
    pub fn open(&self) -> Option<UniformSample> {
        self.open.as_ref().map(|b| UniformSample {
            t: b.index as f64 * self.dt,
            s: b.s / b.n as f64,
            v: b.v / b.n as f64,
            continuous: self.last_closed == Some(b.index - 1),
        })
    }

    /// Number of samples closed since creation (including dropped ones).
    pub fn closed_total(&self) -> u64 {
        self.closed_total
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn clear(&mut self) {
        self.samples.clear();
        self.open = None;
        self.last_closed = None;
        self.closed_total = 0;
    }

    /// Splits the stored samples into runs of consecutive grid points (index ranges).
    pub fn segments(&self) -> Vec<std::ops::Range<usize>> {
        let mut out = Vec::new();
        let mut start = 0;
        for (i, x) in self.samples.iter().enumerate() {
            if i > 0 && !x.continuous {
                out.push(start..i);
                start = i;
            }
        }
        if start < self.samples.len() {
            out.push(start..self.samples.len());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_bins_caps_memory_and_flags_gaps() {
        let mut b = UniformSamples::new(1.0, 3);
        for k in 0..20 {
            b.push(k as f64 * 0.1, k as f64, 1.0 + (k % 2) as f64);
        }
        // t = 0..0.4 -> bin 0 (5 obs), 0.5..1.4 -> bin 1, 1.5.. -> bin 2 (open).
        assert_eq!(b.len(), 2);
        assert!((b.samples()[0].v - 1.4).abs() < 1e-12);
        assert!((b.samples()[1].v - 1.5).abs() < 1e-12);
        b.push(5.0, 50.0, 1.0); // closes bin 2
        b.push(6.0, 60.0, 1.0); // closes bin 5 after a gap
        assert_eq!(b.len(), 3);
        assert_eq!(b.samples()[0].t, 1.0);
        assert!(!b.samples()[2].continuous);
        assert_eq!(b.segments(), vec![0..2, 2..3]);
        assert_eq!(b.open().unwrap().t, 6.0);
        assert!(!b.push(f64::NAN, 0.0, 0.0));
    }
}
