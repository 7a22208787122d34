//! Fit metrics of section 4.4: RMSE (4.6) and NRMSE (4.7).

/// Root mean square error (4.6) between a reference `y` and an estimate `y_hat`.
/// Pairs where either value is not finite are skipped; NaN when nothing is left.
pub fn rmse(y: &[f64], y_hat: &[f64]) -> f64 {
    let (sum, n) = y
        .iter()
        .zip(y_hat)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .fold((0.0, 0usize), |(s, n), (a, b)| (s + (a - b).powi(2), n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Normalised RMSE (4.7): `1 - RMSE(y, y_hat) / RMSE(y, mean(y))`. 1 is a perfect fit, 0 is as
/// good as predicting the mean of the reference, negative is worse. NaN when the reference is
/// constant (the measure is undefined) or empty.
pub fn nrmse(y: &[f64], y_hat: &[f64]) -> f64 {
    let pairs: Vec<(f64, f64)> = y
        .iter()
        .zip(y_hat)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    if pairs.is_empty() {
        return f64::NAN;
    }
    let mean = pairs.iter().map(|p| p.0).sum::<f64>() / pairs.len() as f64;
    let err = (pairs.iter().map(|p| (p.0 - p.1).powi(2)).sum::<f64>() / pairs.len() as f64).sqrt();
    let spread =
        (pairs.iter().map(|p| (p.0 - mean).powi(2)).sum::<f64>() / pairs.len() as f64).sqrt();
    if spread == 0.0 {
        f64::NAN
    } else {
        1.0 - err / spread
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_and_mean_predictions() {
        let y = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(rmse(&y, &y), 0.0);
        assert_eq!(nrmse(&y, &y), 1.0);
        let mean = [2.5; 4];
        assert!(nrmse(&y, &mean).abs() < 1e-15);
        assert!((rmse(&y, &[2.0, 3.0, 4.0, 5.0]) - 1.0).abs() < 1e-15);
        assert!(nrmse(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
        assert!(rmse(&[], &[]).is_nan());
    }
}
