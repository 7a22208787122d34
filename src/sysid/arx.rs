//! ARX models (4.1): `A(q) y[n] = B(q) u[n] + e[n]` with
//! `A(q) = 1 + a_1 q^-1 + ... + a_na q^-na` and `B(q) = b_1 q^-nk + ... + b_nb q^-(nk+nb-1)`
//! (the MATLAB `arx [na nb nk]` convention, so ARX(4,4,1) uses `u[n-1] .. u[n-4]`).
//! Fitted by least squares on one or several contiguous data segments.

use nalgebra::DMatrix;

use super::least_squares::{LsError, NormalEquations};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArxOrders {
    pub na: usize,
    pub nb: usize,
    pub nk: usize,
}

impl ArxOrders {
    /// The thesis' arx441.
    pub const THESIS: ArxOrders = ArxOrders {
        na: 4,
        nb: 4,
        nk: 1,
    };

    /// Number of past outputs / inputs a prediction needs.
    pub fn output_lags(&self) -> usize {
        self.na
    }
    pub fn input_lags(&self) -> usize {
        self.nk + self.nb - 1
    }
    /// Samples at the start of a segment that cannot be used as regression targets.
    pub fn warmup(&self) -> usize {
        self.na.max(self.input_lags())
    }
    pub fn unknowns(&self) -> usize {
        self.na + self.nb
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Arx {
    pub orders: ArxOrders,
    /// a_1 .. a_na.
    pub a: Vec<f64>,
    /// b_1 .. b_nb.
    pub b: Vec<f64>,
}

impl Arx {
    /// Least-squares fit on contiguous segments of (output, input) of equal length.
    pub fn fit_segments(orders: ArxOrders, segments: &[(&[f64], &[f64])]) -> Result<Arx, LsError> {
        let mut ne = NormalEquations::new(orders.unknowns());
        let mut row = vec![0.0; orders.unknowns()];
        for (y, u) in segments {
            if y.len() != u.len() {
                return Err(LsError::Invalid(format!(
                    "segment with {} outputs and {} inputs",
                    y.len(),
                    u.len()
                )));
            }
            for n in orders.warmup()..y.len() {
                Self::regressor(orders, y, u, n, &mut row);
                ne.add(&row, y[n]);
            }
        }
        let theta = ne.solve()?;
        Ok(Arx {
            orders,
            a: theta.iter().take(orders.na).copied().collect(),
            b: theta.iter().skip(orders.na).copied().collect(),
        })
    }

    pub fn fit(orders: ArxOrders, y: &[f64], u: &[f64]) -> Result<Arx, LsError> {
        Self::fit_segments(orders, &[(y, u)])
    }

    /// Regressor row for target `y[n]`: `(-y[n-1] .. -y[n-na], u[n-nk] .. u[n-nk-nb+1])`.
    fn regressor(o: ArxOrders, y: &[f64], u: &[f64], n: usize, row: &mut [f64]) {
        for i in 0..o.na {
            row[i] = -y[n - 1 - i];
        }
        for j in 0..o.nb {
            row[o.na + j] = u[n - o.nk - j];
        }
    }

    /// One-step output from histories given most recent first: `y_past[0] = y[n-1]`,
    /// `u_past[0] = u[n-1]` (so `u_past[nk-1+j]` multiplies `b_{j+1}`). For `nk = 0`, `u_now`
    /// is `u[n]`.
    pub fn step(&self, y_past: &[f64], u_now: f64, u_past: &[f64]) -> f64 {
        let o = self.orders;
        let mut y = 0.0;
        for (a, y_prev) in self.a.iter().zip(y_past).take(o.na) {
            y -= a * y_prev;
        }
        for j in 0..o.nb {
            let lag = o.nk + j; // u[n - lag]
            let u = if lag == 0 { u_now } else { u_past[lag - 1] };
            y += self.b[j] * u;
        }
        y
    }

    /// Free-run simulation over a whole input sequence from zero initial conditions
    /// (the output is given for every input sample).
    pub fn simulate(&self, u: &[f64]) -> Vec<f64> {
        let o = self.orders;
        let mut y = vec![0.0; u.len()];
        let mut yp = vec![0.0; o.na];
        let mut up = vec![0.0; o.input_lags().max(1)];
        for n in 0..u.len() {
            for (i, v) in yp.iter_mut().enumerate() {
                *v = if n > i { y[n - 1 - i] } else { 0.0 };
            }
            for (i, v) in up.iter_mut().enumerate() {
                *v = if n > i { u[n - 1 - i] } else { 0.0 };
            }
            y[n] = self.step(&yp, u[n], &up);
        }
        y
    }

    /// Static gain B(1)/A(1) (infinite when A has a pole at 1).
    pub fn static_gain(&self) -> f64 {
        self.b.iter().sum::<f64>() / (1.0 + self.a.iter().sum::<f64>())
    }

    /// Largest pole magnitude of 1/A(q) (< 1 means stable).
    pub fn spectral_radius(&self) -> f64 {
        let na = self.orders.na;
        if na == 0 {
            return 0.0;
        }
        // Companion matrix of z^na + a1 z^(na-1) + ... + a_na.
        let mut c = DMatrix::zeros(na, na);
        for j in 0..na {
            c[(0, j)] = -self.a[j];
        }
        for i in 1..na {
            c[(i, i - 1)] = 1.0;
        }
        c.complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max)
    }

    pub fn is_stable(&self) -> bool {
        self.spectral_radius() < 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifies_a_known_system_exactly() {
        let truth = Arx {
            orders: ArxOrders {
                na: 2,
                nb: 2,
                nk: 1,
            },
            a: vec![-1.5, 0.7],
            b: vec![0.4, 0.2],
        };
        let u: Vec<f64> = (0..300)
            .map(|n| ((n as f64) * 0.37).sin() + ((n * n) % 7) as f64 * 0.1)
            .collect();
        let y = truth.simulate(&u);
        let est = Arx::fit(truth.orders, &y, &u).unwrap();
        for (e, t) in est
            .a
            .iter()
            .chain(&est.b)
            .zip(truth.a.iter().chain(&truth.b))
        {
            assert!((e - t).abs() < 1e-9, "{est:?}");
        }
        assert!(est.is_stable());
        assert!((truth.spectral_radius() - 0.7f64.sqrt()).abs() < 1e-12);
        assert!((truth.static_gain() - 0.6 / 0.2).abs() < 1e-12);
    }
}
