//! The multipath range error per pixel of an estimate's passes (all of
//! them, one, or all but one), against the direct range.

use tofpipe_sim::profile::C;
use tofpipe_sim::sensor::{phase_of, range_of_phase};

use super::images::Passes;

fn wrap(x: f64, period: f64) -> f64 {
    x - period * (x / period).round()
}

pub(super) fn range_of(re: f64, im: f64, f: f64) -> f64 {
    range_of_phase(phase_of(re, im), f)
}

/// Which passes of an estimate to combine.
#[derive(Debug, Clone, Copy)]
pub(super) enum Use {
    All,
    Only(usize),
    AllBut(usize),
}

/// Multipath range error per pixel (m) of the mean phasor of the passes
/// `which`, against `direct_range`.
pub(super) fn range_error(p: &Passes, direct_range: &[f64], f: f64, which: Use) -> Vec<f64> {
    let amb = C / (2.0 * f);
    let ks: Vec<usize> = match which {
        Use::All => (0..p.re.len()).collect(),
        Use::Only(k) => vec![k],
        Use::AllBut(k) => (0..p.re.len()).filter(|&j| j != k).collect(),
    };
    (0..direct_range.len())
        .map(|i| {
            let (re, im) = ks.iter().fold((0.0, 0.0), |(a, b), &k| (a + p.re[k][i], b + p.im[k][i]));
            wrap(range_of(re, im, f) - direct_range[i], amb)
        })
        .collect()
}

/// The range-error images an estimate's statistics need: of all passes,
/// of each pass alone and of all passes but one (jackknife).
pub(super) struct ErrorImages {
    pub(super) all: Vec<f64>,
    pub(super) per_pass: Vec<Vec<f64>>,
    pub(super) leave_one_out: Vec<Vec<f64>>,
}

impl ErrorImages {
    pub(super) fn new(p: &Passes, direct_range: &[f64], f: f64) -> Self {
        let k = p.re.len();
        ErrorImages {
            all: range_error(p, direct_range, f, Use::All),
            per_pass: (0..k).map(|j| range_error(p, direct_range, f, Use::Only(j))).collect(),
            leave_one_out: if k >= 2 { (0..k).map(|j| range_error(p, direct_range, f, Use::AllBut(j))).collect() } else { Vec::new() },
        }
    }
}
