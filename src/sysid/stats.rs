//! Statistics shared by the predictors, the reports and the benchmarks: one definition of each.

/// The `q` quantile (0..=1) of `values`, linearly interpolated between order statistics (type 7,
/// as numpy's default); NaNs are ignored; None when nothing finite is left.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() || !(0.0..=1.0).contains(&q) {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    Some(v[lo] + (v[hi] - v[lo]) * (pos - lo as f64))
}

/// The median of `values` (NaN when empty).
pub fn median(values: &[f64]) -> f64 {
    quantile(values, 0.5).unwrap_or(f64::NAN)
}

/// The 99th percentile of `values` (NaN when empty).
pub fn p99(values: &[f64]) -> f64 {
    quantile(values, 0.99).unwrap_or(f64::NAN)
}

/// Mean of paired differences with its two-sided 95 % confidence interval (Student t with n - 1
/// degrees of freedom): what a study over seeds can claim about a change that runs on the same
/// traffic and noise as its baseline.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairedMean {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation of the differences (n - 1 in the denominator).
    pub std: f64,
    pub ci95_low: f64,
    pub ci95_high: f64,
}

/// [`PairedMean`] of `differences` (NaNs ignored); None with fewer than two finite values.
pub fn paired_mean(differences: &[f64]) -> Option<PairedMean> {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    let d: Vec<f64> = differences
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    let n = d.len();
    if n < 2 {
        return None;
    }
    let mean = d.iter().sum::<f64>() / n as f64;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64)
        .expect("n >= 2 gives positive degrees of freedom")
        .inverse_cdf(0.975);
    let half = t * std / (n as f64).sqrt();
    Some(PairedMean {
        n,
        mean,
        std,
        ci95_low: mean - half,
        ci95_high: mean + half,
    })
}

/// Level-road interval of the road angle [rad], eq. (5.3) with Tables 5.1/5.2 of the thesis:
/// inside it any road-legal truck holds its set speed, so the speeds seen there are samples of
/// the set speed.
pub const LEVEL_ANGLE_DOWN: f64 = -0.0106;
pub const LEVEL_ANGLE_UP: f64 = 0.0047;

/// Whether `alpha` lies strictly inside the level-road interval.
pub fn is_level(alpha: f64) -> bool {
    alpha > LEVEL_ANGLE_DOWN && alpha < LEVEL_ANGLE_UP
}

/// Moving average with a centred window of `2 * half + 1` samples (shrinking at the ends);
/// a cheap pre-filter so that radar noise does not create peaks or crossings.
pub fn moving_average(x: &[f64], half: usize) -> Vec<f64> {
    let n = x.len();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for v in x {
        prefix.push(prefix.last().unwrap() + v);
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(n);
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// Centred least-squares sums of points `(x, y)`: the line through them is
/// `y = y_mean + slope * (x - x_mean)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LsLine {
    pub x_mean: f64,
    pub y_mean: f64,
    /// Sum of squared x deviations (the slope's standard error is `sigma_y / sxx.sqrt()`).
    pub sxx: f64,
    pub sxy: f64,
}

impl LsLine {
    /// The fit of `points`; None without points.
    pub fn fit<I>(points: I) -> Option<LsLine>
    where
        I: IntoIterator<Item = (f64, f64)> + Clone,
    {
        let (n, sx, sy) = points
            .clone()
            .into_iter()
            .fold((0usize, 0.0, 0.0), |(n, sx, sy), (x, y)| {
                (n + 1, sx + x, sy + y)
            });
        if n == 0 {
            return None;
        }
        let (x_mean, y_mean) = (sx / n as f64, sy / n as f64);
        let (sxy, sxx) = points.into_iter().fold((0.0, 0.0), |(sxy, sxx), (x, y)| {
            (
                sxy + (x - x_mean) * (y - y_mean),
                sxx + (x - x_mean) * (x - x_mean),
            )
        });
        Some(LsLine {
            x_mean,
            y_mean,
            sxx,
            sxy,
        })
    }

    /// dy/dx; None when the x do not spread.
    pub fn slope(&self) -> Option<f64> {
        (self.sxx > 0.0).then(|| self.sxy / self.sxx)
    }

    /// The fitted line at `x` (the mean of y where the slope is undefined).
    pub fn at(&self, x: f64) -> f64 {
        self.y_mean - self.slope().unwrap_or(0.0) * (self.x_mean - x)
    }
}

/// Least-squares slope dy/dx of the points `(x, y)`; None with fewer than two distinct x.
pub fn ls_slope<I>(points: I) -> Option<f64>
where
    I: IntoIterator<Item = (f64, f64)> + Clone,
{
    LsLine::fit(points)?.slope()
}

/// Counts in bins of width `bin` from `lo`: `counts[i]` holds values in
/// `[lo + i bin, lo + (i + 1) bin)`. Its total and the span of the counted bins are kept as
/// values are added, so the predictors, which ask for them at every level-road sample, do not
/// scan the 1200 bins of a speed histogram for them (the counts are whole numbers: the running
/// total equals the sum exactly).
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    pub lo: f64,
    pub bin: f64,
    counts: Vec<f64>,
    total: f64,
    /// First and last bin with a count.
    counted: Option<(usize, usize)>,
}

impl Histogram {
    /// `n` empty bins from `lo`.
    pub fn new(lo: f64, bin: f64, n: usize) -> Histogram {
        Histogram {
            lo,
            bin,
            counts: vec![0.0; n],
            total: 0.0,
            counted: None,
        }
    }

    /// The counts per bin.
    pub fn counts(&self) -> &[f64] {
        &self.counts
    }

    /// The histogram of `values` from their minimum to their maximum; None when they are empty,
    /// not finite or all equal.
    pub fn of(values: &[f64], bin: f64) -> Option<Histogram> {
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        // Also catches NaN bounds.
        if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let mut h = Histogram::new(lo, bin, ((hi - lo) / bin).ceil() as usize + 1);
        for &v in values {
            h.add(v);
        }
        Some(h)
    }

    /// Counts `x`; values outside the bins are ignored.
    pub fn add(&mut self, x: f64) {
        let bin = ((x - self.lo) / self.bin).floor();
        if bin >= 0.0 && (bin as usize) < self.counts.len() {
            let i = bin as usize;
            self.counts[i] += 1.0;
            self.total += 1.0;
            self.counted = Some(match self.counted {
                Some((lo, hi)) => (lo.min(i), hi.max(i)),
                None => (i, i),
            });
        }
    }

    pub fn total(&self) -> f64 {
        self.total
    }

    /// The bin holding `x` (clamped to 0 below `lo`, unbounded above).
    pub fn bin_of(&self, x: f64) -> usize {
        ((x - self.lo) / self.bin) as usize
    }

    /// Value at `pos` bins from `lo` (`i + 0.5` is the centre of bin `i`).
    pub fn value_at(&self, pos: f64) -> f64 {
        self.lo + pos * self.bin
    }

    /// Count of the bins whose centres are within `half_width` of `x`.
    pub fn count_within(&self, x: f64, half_width: f64) -> f64 {
        let lo = ((x - half_width - self.lo) / self.bin - 0.5)
            .ceil()
            .max(0.0) as usize;
        let hi = ((x + half_width - self.lo) / self.bin - 0.5).floor();
        if hi < 0.0 {
            return 0.0;
        }
        let hi = (hi as usize).min(self.counts.len().saturating_sub(1));
        self.counts.get(lo..=hi).map_or(0.0, |c| c.iter().sum())
    }

    /// The first bin at which the cumulative count reaches `q` of the total (the last bin when
    /// it never does).
    pub fn quantile_bin(&self, q: f64) -> usize {
        let target = q * self.total;
        // Empty bins add nothing: the scan may start at the first count (bin 0 answers a
        // target of zero, as the scan from bin 0 would).
        let first = match self.counted {
            Some((lo, _)) if target > 0.0 => lo,
            _ => 0,
        };
        let mut acc = 0.0;
        for (i, &c) in self.counts.iter().enumerate().skip(first) {
            acc += c;
            if acc >= target {
                return i;
            }
        }
        self.counts.len() - 1
    }

    /// Gaussian kernel density (std `std`, in value units, truncated at 3 std) at each bin from
    /// `first` on: the bin with the largest density, and the density as a function of the bin.
    /// Bins with no count within the kernel are never the mode.
    pub fn kernel_argmax(&self, std: f64, first: usize) -> (usize, impl Fn(usize) -> f64 + '_) {
        let half = ((3.0 * std / self.bin).ceil() as usize).max(1);
        let w: Vec<f64> = (0..=half)
            .map(|k| (-0.5 * (k as f64 * self.bin / std).powi(2)).exp())
            .collect();
        let (h, n) = (&self.counts, self.counts.len());
        let near = move |i: usize| (i.saturating_sub(half), (i + half + 1).min(n));
        let density = move |i: usize| -> f64 {
            let (lo, hi) = near(i);
            (lo..hi).map(|j| h[j] * w[i.abs_diff(j)]).sum()
        };
        let (mut best, mut best_c) = (first, f64::NEG_INFINITY);
        // Only bins within a kernel of a count can be the mode: the rest are not visited (a
        // truck's level speeds fill a few dozen of the 1200 bins, and this runs per sample).
        let Some((lo_count, hi_count)) = self.counted else {
            return (best, density);
        };
        for i in first.max(lo_count.saturating_sub(half))..n.min(hi_count + half + 1) {
            let (lo, hi) = near(i);
            if h[lo..hi].iter().all(|&c| c == 0.0) {
                continue;
            }
            let c = density(i);
            if c > best_c {
                (best, best_c) = (i, c);
            }
        }
        (best, density)
    }

    /// The kernel mode at or above bin `first`, refined between bins to the vertex of the
    /// parabola through the densities of the best bin and its neighbours.
    pub fn kernel_mode(&self, std: f64, first: usize) -> f64 {
        let (best, density) = self.kernel_argmax(std, first);
        let mut x = best as f64 + 0.5;
        if best > 0 && best + 1 < self.counts.len() {
            let (a, b, c) = (density(best - 1), density(best), density(best + 1));
            let d = a - 2.0 * b + c;
            if d < 0.0 {
                x += (0.5 * (a - c) / d).clamp(-0.5, 0.5);
            }
        }
        self.value_at(x)
    }
}
/// Mode of a sample: its histogram with bins of `bin` smoothed by a Gaussian kernel of std
/// `std`, the centre of the densest bin (the value itself when all values are equal).
pub fn kernel_mode_of(values: &[f64], bin: f64, std: f64) -> f64 {
    match Histogram::of(values, bin) {
        Some(h) => h.value_at(h.kernel_argmax(std, 0).0 as f64 + 0.5),
        None => values.iter().copied().fold(f64::INFINITY, f64::min),
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn paired_mean_interval_is_the_textbook_t_interval() {
        // n = 2: t(0.975, 1 df) = 12.706; differences 1 and 3: mean 2, std sqrt(2).
        let p = paired_mean(&[1.0, 3.0, f64::NAN]).unwrap();
        assert_eq!(p.n, 2);
        assert!((p.mean - 2.0).abs() < 1e-12 && (p.std - 2f64.sqrt()).abs() < 1e-12);
        let half = 12.706 * 2f64.sqrt() / 2f64.sqrt();
        assert!((p.ci95_high - (2.0 + half)).abs() < 1e-3, "{p:?}");
        // n = 10 (9 df: t = 2.262), the interval narrows with the square root of n.
        let d: Vec<f64> = (0..10).map(|k| k as f64).collect();
        let p = paired_mean(&d).unwrap();
        let std = (d.iter().map(|x| (x - 4.5f64).powi(2)).sum::<f64>() / 9.0).sqrt();
        assert!(
            (p.ci95_low - (4.5 - 2.262 * std / 10f64.sqrt())).abs() < 1e-3,
            "{p:?}"
        );
        assert!(paired_mean(&[1.0]).is_none());
    }
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(quantile(&v, 0.0), Some(1.0));
        assert_eq!(quantile(&v, 1.0), Some(4.0));
        assert_eq!(median(&v), 2.5);
        // numpy.percentile([1, 2, 3, 4], 99) = 3.97
        assert!((p99(&v) - 3.97).abs() < 1e-12);
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[f64::NAN, 7.0], 0.5), Some(7.0));
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn slope_of_a_noisy_line_and_degenerate_inputs() {
        let pts: Vec<(f64, f64)> = (0..10)
            .map(|i| {
                (
                    i as f64,
                    2.0 * i as f64 + if i % 2 == 0 { 0.1 } else { -0.1 },
                )
            })
            .collect();
        // Alternating +-0.1 noise tilts the fit by 0.1 * 10 / 165 over 0..9: 2 - 0.00606.
        assert!((ls_slope(pts.iter().copied()).unwrap() - (2.0 - 1.0 / 165.0)).abs() < 1e-9);
        assert_eq!(ls_slope([(1.0, 1.0)]), None);
        assert_eq!(ls_slope([(1.0, 1.0), (1.0, 2.0)]), None);
    }

    #[test]
    fn level_road_is_the_open_interval_of_eq_5_3() {
        assert!(is_level(0.0) && is_level(-0.0105) && is_level(0.0046));
        assert!(!is_level(LEVEL_ANGLE_DOWN) && !is_level(LEVEL_ANGLE_UP));
        assert!(!is_level(-0.02) && !is_level(0.01) && !is_level(f64::NAN));
    }

    #[test]
    fn moving_average_is_centred_and_shrinks_at_the_ends() {
        assert_eq!(moving_average(&[0.0, 3.0, 0.0], 1), vec![1.5, 1.0, 1.5]);
        // A centred window leaves a straight line unchanged away from the ends; at the ends it
        // averages what there is (x[0..=2] for the first of `half` = 2).
        let line: Vec<f64> = (0..9).map(|i| 2.0 * i as f64).collect();
        let m = moving_average(&line, 2);
        for i in 2..7 {
            assert!((m[i] - line[i]).abs() < 1e-12, "{m:?}");
        }
        assert!(
            (m[0] - 2.0).abs() < 1e-12 && (m[8] - 14.0).abs() < 1e-12,
            "{m:?}"
        );
    }

    #[test]
    fn line_fit_gives_the_value_at_any_x_and_the_spread_of_x() {
        // y = 3 - 0.5 x on x = -4..0: the fit at 0 is 3, sxx = sum (x + 2)^2 = 10.
        let pts: Vec<(f64, f64)> = (-4..=0).map(|x| (x as f64, 3.0 - 0.5 * x as f64)).collect();
        let l = LsLine::fit(pts.iter().copied()).unwrap();
        assert!((l.at(0.0) - 3.0).abs() < 1e-12 && (l.at(-2.0) - 4.0).abs() < 1e-12);
        assert!((l.sxx - 10.0).abs() < 1e-12);
        // Without spread in x the line is the mean of y.
        let flat = LsLine::fit([(1.0, 2.0), (1.0, 4.0)]).unwrap();
        assert_eq!((flat.slope(), flat.at(7.0)), (None, 3.0));
        assert_eq!(LsLine::fit(std::iter::empty()), None);
    }

    #[test]
    fn the_running_total_and_span_are_those_of_the_counts() {
        let mut h = Histogram::new(10.0, 0.5, 40);
        assert_eq!((h.total(), h.quantile_bin(0.5), h.counted), (0.0, 0, None));
        // Values inside and outside the bins, in no order.
        for k in 0..500 {
            h.add(5.0 + ((k * 37) % 211) as f64 * 0.13);
        }
        let sum: f64 = h.counts().iter().sum();
        assert_eq!(h.total(), sum);
        let first = h.counts().iter().position(|&c| c > 0.0).unwrap();
        let last = h.counts().iter().rposition(|&c| c > 0.0).unwrap();
        assert_eq!(h.counted, Some((first, last)));
        // The quantile scan from the first count gives the scan from bin 0.
        for q in [0.0, 0.01, 0.25, 0.5, 0.9, 1.0] {
            let mut acc = 0.0;
            let naive = h
                .counts()
                .iter()
                .position(|&c| {
                    acc += c;
                    acc >= q * sum
                })
                .unwrap_or(h.counts().len() - 1);
            assert_eq!(h.quantile_bin(q), naive, "q = {q}");
        }
    }

    #[test]
    fn histogram_counts_in_half_open_bins_and_finds_its_quantile_bin() {
        let mut h = Histogram::new(0.0, 0.5, 4);
        for x in [0.0, 0.49, 0.5, 1.9, 2.0, -0.1] {
            h.add(x);
        }
        // 2.0 and -0.1 lie outside [0, 2).
        assert_eq!(h.counts, vec![2.0, 1.0, 0.0, 1.0]);
        assert_eq!(h.total(), 4.0);
        assert_eq!(h.quantile_bin(0.5), 0);
        assert_eq!(h.quantile_bin(0.75), 1);
        assert_eq!(h.quantile_bin(1.0), 3);
        assert_eq!(h.bin_of(1.2), 2);
        assert_eq!(h.value_at(2.5), 1.25);
        // Bin centres 0.25 and 0.75 lie within 0.3 of 0.5, 1.25 does not; all four within 0.8
        // of 1.0; windows off the bins count nothing.
        assert_eq!(h.count_within(0.5, 0.3), 3.0);
        assert_eq!(h.count_within(1.0, 0.8), 4.0);
        assert_eq!(h.count_within(0.0, 0.3), 2.0);
        assert_eq!(h.count_within(-1.0, 0.3), 0.0);
        assert_eq!(h.count_within(5.0, 0.3), 0.0);
    }

    #[test]
    fn kernel_mode_lies_between_bins_and_ignores_what_is_below_the_floor() {
        // Equal counts in two neighbouring bins: the refined mode is their common edge.
        let mut h = Histogram::new(0.0, 0.1, 100);
        for _ in 0..10 {
            h.add(5.05);
            h.add(5.15);
        }
        assert!(
            (h.kernel_mode(0.1, 0) - 5.1).abs() < 1e-9,
            "{}",
            h.kernel_mode(0.1, 0)
        );
        // A larger cluster below the floor bin does not count.
        for _ in 0..50 {
            h.add(1.05);
        }
        assert!((h.kernel_mode(0.1, 0) - 1.05).abs() < 0.05);
        assert!((h.kernel_mode(0.1, h.bin_of(3.0)) - 5.1).abs() < 1e-9);
        // A wide kernel merges a narrow spike into the broad cluster next to it.
        let mut g = Histogram::new(0.0, 0.05, 400);
        for i in 0..60 {
            g.add(10.0 + 0.01 * i as f64); // 10.0 .. 10.6, uniform
        }
        for _ in 0..8 {
            g.add(11.5);
        }
        assert!(g.kernel_mode(0.02, 0) > 11.4);
        assert!((g.kernel_mode(0.3, 0) - 10.3).abs() < 0.15);
    }

    #[test]
    fn kernel_mode_of_a_sample_is_the_centre_of_its_densest_bin() {
        let mut x = vec![20.0, 21.0, 22.0];
        x.extend(std::iter::repeat_n(22.2, 10));
        let m = kernel_mode_of(&x, 0.01, 0.05);
        assert!((m - 22.2).abs() <= 0.01, "{m}");
        assert_eq!(kernel_mode_of(&[3.0, 3.0], 0.01, 0.05), 3.0);
        // Bins from the smallest value: 1.0 falls in [1.0, 1.25), whose centre is 1.125.
        assert_eq!(kernel_mode_of(&[0.0, 1.0, 1.0, 1.0], 0.25, 0.1), 1.125);
    }
}
