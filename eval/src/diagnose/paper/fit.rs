//! Fitting the profile's free parameters (those its file marks "assumed",
//! and the truncation of the multipath series) to the observations of the
//! straight pipe, by a full grid: every combination is rendered, each
//! observation's cost (its [`Target::cost`]) is summed, and a small pull
//! towards the starting values breaks ties between combinations that fit
//! equally well.
//!
//! Only the straight pipe's observations enter the fit: one frame each,
//! so the grid of 384 combinations costs about two minutes. The others (the
//! speeds, the lost view, Figure 9) need whole approach runs; they are
//! computed with the fitted profile afterwards, not fitted.

use super::observations::{OBSERVATIONS, Target};
use serde::Serialize;

/// A free parameter: its profile key, its grid, and the assignments that
/// set it.
#[derive(Debug, Clone, Copy)]
pub struct FreeParam {
    pub key: &'static str,
    pub grid: &'static [f64],
    /// Why it is free (the profile's own words).
    pub why: &'static str,
    sets: fn(f64) -> Vec<String>,
}

impl FreeParam {
    pub fn sets(&self, v: f64) -> Vec<String> {
        (self.sets)(v)
    }
}

/// The free parameters.
pub const FREE: [FreeParam; 4] = [
    FreeParam {
        key: "sensor.multipath.bounces",
        grid: &[1.0, 2.0, 3.0, 4.0],
        why: "the multipath series is truncated; a pipe's wall sees itself at every bounce",
        sets: |v| vec![format!("sensor.multipath.bounces={}", v.round() as i64)],
    },
    FreeParam {
        key: "sensor.wiggling.h3",
        grid: &[-0.06, -0.045, -0.03, -0.015, 0.0, 0.015, 0.03, 0.045],
        why: "assumed: the sources give no size for the SR3000's wiggling",
        sets: |v| vec![format!("sensor.wiggling.h3={v}")],
    },
    FreeParam {
        key: "sensor.psf.tail.weight",
        grid: &[0.01, 0.03, 0.1],
        why: "assumed: the sources give no numbers for the SR3000's scattering (tail.weight_edge kept at twice it)",
        sets: |v| vec![format!("sensor.psf.tail.weight={v}"), format!("sensor.psf.tail.weight_edge={}", 2.0 * v)],
    },
    FreeParam {
        key: "sensor.radiometry.electrons_per_count",
        grid: &[3.0, 4.5, 6.0, 8.0],
        why: "assumed: sets where the paper's 500-count gate falls, and so the density fall-off",
        sets: |v| vec![format!("sensor.radiometry.electrons_per_count={v}")],
    },
];

/// Weight of the pull towards the starting values, per squared grid span.
pub const PULL: f64 = 0.05;

/// The observations the fit uses (one frame of the straight pipe).
pub const FITTED_OBSERVATIONS: [&str; 3] = [super::observations::DIAMETER, "cone_steepness", "density_falloff_m"];

/// One grid point: parameter values and the observations' values there.
#[derive(Debug, Clone, Serialize)]
pub struct GridPoint {
    pub params: Vec<f64>,
    /// Per [`FITTED_OBSERVATIONS`]: the value, or `None` where the run gave none.
    pub values: Vec<Option<f64>>,
    pub cost: f64,
}

/// The cost of one grid point: the targets' costs (a missing value costs
/// as much as an error of 3 tolerances), plus the pull.
pub fn cost(values: &[Option<f64>], params: &[f64], start: &[f64]) -> f64 {
    let mut c = 0.0;
    for (key, v) in FITTED_OBSERVATIONS.iter().zip(values) {
        let target: Target = match OBSERVATIONS.iter().find(|o| o.key == *key) {
            Some(o) => o.target,
            None => continue,
        };
        c += v.map_or(9.0, |v| target.cost(v));
    }
    for ((p, s), f) in params.iter().zip(start).zip(FREE.iter()) {
        let span = f.grid.iter().copied().fold(f64::MIN, f64::max) - f.grid.iter().copied().fold(f64::MAX, f64::min);
        if span > 0.0 {
            c += PULL * ((p - s) / span).powi(2);
        }
    }
    c
}

/// Every combination of the grid, in a fixed order (the last parameter
/// fastest).
pub fn combinations() -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new()];
    for f in &FREE {
        out = out.into_iter().flat_map(|head| f.grid.iter().map(move |&v| [head.clone(), vec![v]].concat())).collect();
    }
    out
}

/// The grid value of parameter `p` nearest to `v`.
pub fn nearest(p: &FreeParam, v: f64) -> f64 {
    p.grid.iter().copied().min_by(|a, b| (a - v).abs().total_cmp(&(b - v).abs())).unwrap_or(v)
}

/// Assignments that set every free parameter to `params`.
pub fn sets_of(params: &[f64]) -> Vec<String> {
    FREE.iter().zip(params).flat_map(|(f, &v)| f.sets(v)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_holds_every_combination_once() {
        let c = combinations();
        assert_eq!(c.len(), FREE.iter().map(|f| f.grid.len()).product::<usize>());
        let mut d = c.clone();
        d.sort_by(|a, b| a.partial_cmp(b).unwrap());
        d.dedup();
        assert_eq!(d.len(), c.len());
    }

    #[test]
    fn the_pull_decides_only_between_equal_fits() {
        let start = [1.0, 0.03, 0.01, 3.0];
        let good = [Some(0.60), Some(-0.02), Some(1.5)];
        let bad = [Some(0.45), Some(-0.02), Some(1.5)];
        // At the start, a 25 % diameter error costs (0.25 / 0.2)^2 = 1.56.
        assert!((cost(&bad, &start, &start) - 1.5625).abs() < 1e-9);
        // The farthest grid point with a perfect fit costs the pull alone.
        let far = [4.0, -0.06, 0.1, 8.0];
        assert!(cost(&good, &far, &start) < cost(&bad, &start, &start));
        assert!(cost(&good, &start, &start) < cost(&good, &far, &start));
    }
}
