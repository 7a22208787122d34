//! Piecewise-linear curves y(x), clamped at the ends (torque curves, tables).

#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    points: Vec<(f64, f64)>,
}

impl Curve {
    /// Points must have strictly increasing x.
    pub fn new(points: Vec<(f64, f64)>) -> Curve {
        assert!(!points.is_empty(), "a curve needs at least one point");
        debug_assert!(points.windows(2).all(|w| w[1].0 > w[0].0));
        Curve { points }
    }

    pub fn constant(y: f64) -> Curve {
        Curve::new(vec![(0.0, y)])
    }

    /// Linear interpolation, constant beyond the first and last points.
    pub fn eval(&self, x: f64) -> f64 {
        let p = &self.points;
        if x <= p[0].0 {
            return p[0].1;
        }
        if x >= p[p.len() - 1].0 {
            return p[p.len() - 1].1;
        }
        let i = p.partition_point(|q| q.0 <= x);
        let (x0, y0) = p[i - 1];
        let (x1, y1) = p[i];
        y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    }

    pub fn max_y(&self) -> f64 {
        self.points.iter().map(|p| p.1).fold(f64::MIN, f64::max)
    }

    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn interpolates_and_clamps() {
        let c = Curve::new(vec![(0.0, 0.0), (10.0, 20.0)]);
        assert_eq!(c.eval(-1.0), 0.0);
        assert_eq!(c.eval(5.0), 10.0);
        assert_eq!(c.eval(11.0), 20.0);
    }
}
