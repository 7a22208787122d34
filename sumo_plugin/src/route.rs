//! A vehicle's route as a 1D road: distance along the route from SUMO's (route index, road,
//! lane position), and the slope map ahead as a [`leadpredict::road::Road`] built from the
//! network's 3D lane shapes.

use std::sync::Arc;

use leadpredict::road::Road;

use crate::sumo::{Result, Sumo, SumoError};

/// The geometry of one route (a sequence of edges).
#[derive(Debug, Clone)]
pub struct RouteGeometry {
    pub edges: Vec<String>,
    /// Distance from the route start to the start of each edge [m] (internal junction lanes included).
    offsets: Vec<f64>,
    /// Length of each edge's rightmost lane [m].
    lengths: Vec<f64>,
    road: Arc<Road>,
}

/// Grade bins (start, grade) of a 3D polyline starting at route distance `offset`, with lane
/// positions scaled to the lane's length the way SUMO maps positions onto its shape.
fn shape_bins(shape: &[[f64; 3]], lane_length: f64, offset: f64, bins: &mut Vec<(f64, f64)>) {
    let seg_len = |a: &[f64; 3], b: &[f64; 3]| {
        ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()
    };
    let total: f64 = shape.windows(2).map(|w| seg_len(&w[0], &w[1])).sum();
    if total <= 0.0 {
        return;
    }
    let scale = lane_length / total;
    let mut along = 0.0;
    for w in shape.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let len = seg_len(a, b);
        let run = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if len > 1e-6 && run > 1e-6 {
            bins.push((offset + along * scale, (b[2] - a[2]) / run));
        }
        along += len;
    }
}

impl RouteGeometry {
    /// Reads the lane shapes of `edges` from SUMO.
    pub fn build(sumo: &Sumo, name: &str, edges: &[String]) -> Result<RouteGeometry> {
        let mut lanes = Vec::with_capacity(edges.len());
        let mut starts = Vec::with_capacity(edges.len());
        let mut start = 0.0;
        for (i, edge) in edges.iter().enumerate() {
            let lane = format!("{edge}_0");
            lanes.push((sumo.lane_length(&lane)?, sumo.lane_shape(&lane)?));
            starts.push(start);
            if i + 1 < edges.len() {
                start += sumo.distance_road(edge, 0.0, &edges[i + 1], 0.0)?;
            }
        }
        Self::from_lanes(name, edges, &lanes, starts)
    }

    /// The geometry from each edge's rightmost lane (`(length, 3D shape)`) and the route
    /// distance to each edge's start (SUMO's driving distance, junctions included): what
    /// [`RouteGeometry::build`] reads from SUMO, given by a TraCI client instead.
    pub fn from_lanes(
        name: &str,
        edges: &[String],
        lanes: &[(f64, Vec<[f64; 3]>)],
        offsets: Vec<f64>,
    ) -> Result<RouteGeometry> {
        if edges.is_empty() {
            return Err(SumoError::Sumo(format!("route of {name} has no edges")));
        }
        if lanes.len() != edges.len() || offsets.len() != edges.len() {
            return Err(SumoError::Sumo(format!(
                "route of {name}: {} edges but {} lanes and {} edge offsets",
                edges.len(),
                lanes.len(),
                offsets.len()
            )));
        }
        let lengths: Vec<f64> = lanes.iter().map(|(length, _)| *length).collect();
        let mut bins: Vec<(f64, f64)> = Vec::new();
        let mut prev_end_z: Option<f64> = None;
        for (i, (length, shape)) in lanes.iter().enumerate() {
            let offset = offsets[i];
            if let (Some(z_end), Some(first)) = (prev_end_z, shape.first()) {
                // The junction between two edges: a straight ramp between their end heights.
                let prev_end = offsets[i - 1] + lengths[i - 1];
                let gap = offset - prev_end;
                if gap > 1e-6 {
                    bins.push((prev_end, (first[2] - z_end) / gap));
                }
            }
            shape_bins(shape, *length, offset, &mut bins);
            prev_end_z = shape.last().map(|p| p[2]);
        }
        bins.dedup_by(|b, a| b.0 <= a.0 + 1e-6);
        let (s, grade): (Vec<f64>, Vec<f64>) = bins.into_iter().unzip();
        let road = Road::from_bins(name, s, grade)
            .map_err(|e| SumoError::Sumo(format!("slope map of route {name}: {e}")))?;
        Ok(RouteGeometry {
            edges: edges.to_vec(),
            offsets,
            lengths,
            road: Arc::new(road),
        })
    }

    /// Distance along the route [m] of a vehicle at `lane_pos` on `road_id` with route index `index`
    /// (on an internal junction lane the index is still that of the edge before it).
    pub fn position(&self, index: usize, road_id: &str, lane_pos: f64) -> f64 {
        self.position_on(index, road_id.starts_with(':'), lane_pos)
    }

    /// [`RouteGeometry::position`] given whether the road is an internal junction lane.
    pub fn position_on(&self, index: usize, on_junction: bool, lane_pos: f64) -> f64 {
        let i = index.min(self.offsets.len() - 1);
        if on_junction {
            self.offsets[i] + self.lengths[i] + lane_pos
        } else {
            self.offsets[i] + lane_pos
        }
    }

    /// Route length [m].
    pub fn length(&self) -> f64 {
        self.offsets[self.offsets.len() - 1] + self.lengths[self.lengths.len() - 1]
    }

    /// The slope map along the route.
    pub fn road(&self) -> Arc<Road> {
        Arc::clone(&self.road)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_bins_give_rise_over_run() {
        let shape = [[0.0, 0.0, 0.0], [100.0, 0.0, 2.0], [200.0, 0.0, 1.0]];
        let len3d = (100.0f64.powi(2) + 4.0).sqrt() + (100.0f64.powi(2) + 1.0).sqrt();
        let mut bins = Vec::new();
        shape_bins(&shape, len3d, 50.0, &mut bins);
        assert_eq!(bins.len(), 2);
        assert_eq!(bins[0], (50.0, 0.02));
        assert!((bins[1].0 - (50.0 + (100.0f64.powi(2) + 4.0).sqrt())).abs() < 1e-9);
        assert!((bins[1].1 + 0.01).abs() < 1e-12);
    }
}
