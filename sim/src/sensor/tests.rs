//! Tests of the whole read-out against independent expectations: analytic
//! phasors in, formulas or direct sums to compare with.

use super::confidence::{DARK, NO_SIGNAL, SATURATED};
use super::*;
use crate::profile::{C, CameraProfile};
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use tofpipe_core::camera::CameraModel;

const F20: f64 = 20e6;

fn cam(w: usize, h: usize) -> CameraModel {
    CameraModel::centred(w, h, 0.008, 40e-6)
}

/// A single light path of amplitude `a` at range `d` (path length 2 d),
/// DC `dc`.
fn put(l: &mut LightImage, p: usize, a: f64, d: f64, dc: f64, f: f64) {
    let phi = phase_of_path(2.0 * d, f);
    l.re[p] = a * phi.cos();
    l.im[p] = -a * phi.sin();
    l.dc[p] = dc;
}

/// Signed range difference, wrapped into (-d_max/2, d_max/2].
fn wrapped_diff(a: f64, b: f64, f: f64) -> f64 {
    let dmax = C / (2.0 * f);
    (a - b + dmax / 2.0).rem_euclid(dmax) - dmax / 2.0
}

fn sr3000() -> CameraProfile {
    CameraProfile::load("sr3000", &[]).unwrap()
}

#[test]
fn ideal_read_out_is_the_exact_demodulation() {
    // The formula of the ideal camera, written out here independently:
    // range = c mod(-arg C, 2 pi) / (4 pi f), amplitude |C|, intensity
    // DC + ambient. Bit-for-bit, since the ideal chain multiplies by 1.
    let cfg = SensorConfig { ambient: Ambient { enabled: true, level: 0.125 }, ..Default::default() };
    let (w, h) = (16, 8);
    let mut l = LightImage::zeros(w, h);
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    for p in 1..w * h {
        l.re[p] = r.random::<f64>() * 2.0 - 1.0;
        l.im[p] = r.random::<f64>() * 2.0 - 1.0;
        l.dc[p] = l.re[p].hypot(l.im[p]) * (1.0 + r.random::<f64>());
    }
    let o = read_out(&cfg, F20, &cam(w, h), &l, 1, 0);
    for p in 0..w * h {
        let a = l.re[p].hypot(l.im[p]);
        let phi = (-l.im[p]).atan2(l.re[p]).rem_euclid(2.0 * PI);
        let range = if a > 0.0 { (C * phi / (4.0 * PI * F20)) as f32 } else { 0.0 };
        assert_eq!(o.range[p], range, "pixel {p}");
        assert_eq!(o.amplitude[p], a as f32);
        assert_eq!(o.intensity[p], (l.dc[p] + 0.125) as f32);
        // pixel 0 has no light: flagged, every other pixel fully confident
        let (fl, c) = if p == 0 { (NO_SIGNAL, 0.0) } else { (0, 1.0) };
        assert_eq!((o.flags[p], o.confidence[p]), (fl, c), "pixel {p}");
    }
    assert!(o.taps.is_none());
    assert_eq!(o.electrons_per_count, 1.0);
}

#[test]
fn a_wall_at_8_m_reads_half_a_metre_at_20_mhz() {
    // c / (2 f) = 7.494811 m, so 8.0 m wraps to 0.505189 m. Through the
    // ideal path and through the taps with the ADC: rounding each tap by at
    // most half a count moves X and Y by at most 1 count, the phase by at
    // most sqrt(2) / (2 A) = 2e-4 rad at A = 3300 counts, 0.25 mm;
    // tolerance 1 mm.
    let expect = 8.0 - C / (2.0 * F20);
    assert!((expect - 0.505_189).abs() < 1e-6);
    let mut l = LightImage::zeros(1, 1);
    put(&mut l, 0, 0.2, 8.0, 0.2, F20);
    let o = read_out(&SensorConfig::default(), F20, &cam(1, 1), &l, 0, 0);
    assert!((o.range[0] as f64 - expect).abs() < 1e-5, "{}", o.range[0]);
    let mut cfg = sr3000().sensor;
    cfg.noise.enabled = false;
    cfg.wiggling.enabled = false;
    cfg.fpn.enabled = false;
    cfg.psf.enabled = false;
    let o = read_out(&cfg, F20, &cam(1, 1), &l, 0, 0);
    assert!(o.amplitude[0] > 3000.0, "{}", o.amplitude[0]);
    assert!((o.range[0] as f64 - expect).abs() < 1e-3, "{}", o.range[0]);
}

/// Per-pixel standard deviation of range over `frames` read-outs.
fn range_sigma(cfg: &SensorConfig, l: &LightImage, frames: u64, f: f64, seed: u64) -> Vec<f64> {
    let n = l.re.len();
    let camera = cam(l.width, l.height);
    let sensor = Sensor::new(cfg, f, &camera);
    let (mut s1, mut s2) = (vec![0.0; n], vec![0.0; n]);
    for fr in 0..frames {
        let o = sensor.read_out(l, seed, fr);
        for p in 0..n {
            // deviations from the true range (3 m) keep the sum well
            // conditioned; no pixel comes near a wrap
            let d = o.range[p] as f64 - 3.0;
            s1[p] += d;
            s2[p] += d * d;
        }
    }
    let k = frames as f64;
    (0..n).map(|p| ((s2[p] - s1[p] * s1[p] / k) / (k - 1.0)).sqrt()).collect()
}

#[test]
fn range_noise_follows_the_derived_noise_law_over_two_decades() {
    // Tap model (noise.rs): A = demodulated amplitude, B = tap offset, in
    // electrons. Derived law sigma_d = c/(4 pi f) sqrt(B + s^2)/(sqrt(2) A),
    // which is the grasping paper eq. 1 times 2/pi. Radiometry 1 e- per unit, so the
    // light image holds electrons directly: |C| = A / m, DC = B.
    //
    // Tolerance 10 % (the issue's). Statistics: 2000 frames give the
    // sample sigma to 1/sqrt(2 * 1999) = 1.6 %, so 10 % is over 6 standard
    // errors for each of the 14 pixels; the first-order (small-noise) law
    // itself is off by under 3 % at the noisiest pixel (0.22 rad phase
    // noise: relative correction of order sigma_phi^2 / 2).
    let frames = 2000;
    let m = 0.5;
    let dmax = C / (2.0 * F20);
    let cases: Vec<(f64, f64, f64, f64)> = {
        let mut v = Vec::new();
        // (A, B, read noise e-, electrons per count); the first ten with
        // shot noise only: amplitudes 100 .. 10000 e-, B = 2A (own light
        // only, m = 0.5) and B = 10A (with ambient).
        for a in [100.0, 300.0, 1000.0, 3000.0, 10000.0] {
            v.push((a, 2.0 * a, 0.0, 1.0));
            v.push((a, 10.0 * a, 0.0, 1.0));
        }
        // read noise larger than the shot noise, and an ADC of 8 e- per
        // count (q^2/12 = 5.3 e-^2): ignoring s^2 would be 40-60 % off
        v.push((300.0, 600.0, 30.0, 8.0));
        v.push((1000.0, 2000.0, 60.0, 8.0));
        v
    };
    for (i, &(a, b, read, e)) in cases.iter().enumerate() {
        let mut cfg = SensorConfig::default();
        cfg.radiometry.demodulation_contrast = m;
        cfg.radiometry.electrons_per_count = e;
        cfg.noise = Noise { enabled: true, shot: true, read_noise_e: read };
        cfg.quantization = Quantization { enabled: e != 1.0, bits: 20 };
        let mut l = LightImage::zeros(1, 1);
        put(&mut l, 0, a / m, 3.0, b, F20);
        let sigma = range_sigma(&cfg, &l, frames, F20, 42 + i as u64)[0];
        let s2 = read * read + if e != 1.0 { e * e / 12.0 } else { 0.0 };
        let derived = C / (4.0 * PI * F20) * (b + s2).sqrt() / (2f64.sqrt() * a);
        let ratio = sigma / derived;
        assert!((ratio - 1.0).abs() < 0.10, "case {i} A={a} B={b}: sigma {sigma} vs derived {derived}");
        // The grasping paper eq. 1 with the tap amplitude is pi/2 too large; with
        // the light's modulation amplitude in a 50 % duty window,
        // A_light = (pi/2) A, it is the derived law.
        let lange_tap = dmax / 8f64.sqrt() * (b + s2).sqrt() / (2.0 * a);
        let lange_light = dmax / 8f64.sqrt() * (b + s2).sqrt() / (2.0 * (PI / 2.0) * a);
        assert!((sigma / lange_tap - 2.0 / PI).abs() < 0.1 * 2.0 / PI, "case {i}");
        assert!((sigma / lange_light - 1.0).abs() < 0.10, "case {i}");
    }
}

#[test]
fn saturation_is_flagged_at_the_full_well_and_close_bright_targets_are_flagged() {
    // Noise off: the largest tap mean is B + A = R T (DC + m |C|); with a
    // single path (DC = |C| = a) it reaches the full well at
    // a* = full_well / (R T (1 + m)).
    let p = sr3000();
    let mut cfg = p.sensor.clone();
    cfg.noise.enabled = false;
    cfg.wiggling.enabled = false;
    cfg.fpn.enabled = false;
    cfg.psf.enabled = false;
    cfg.vignetting.enabled = false;
    cfg.emitter_pattern.enabled = false;
    let rt = cfg.radiometry.electrons_per_unit();
    let a_star = cfg.saturation.full_well_e / (rt * (1.0 + cfg.radiometry.demodulation_contrast));
    let mut l = LightImage::zeros(2, 1);
    // put each pixel at a phase where tap 0 carries the peak (range 0+)
    put(&mut l, 0, 0.98 * a_star, 1e-4, 0.98 * a_star, F20);
    put(&mut l, 1, 1.02 * a_star, 1e-4, 1.02 * a_star, F20);
    let o = read_out(&cfg, F20, &cam(2, 1), &l, 0, 0);
    assert_eq!(o.flags[0] & SATURATED, 0);
    assert!(o.confidence[0] > 0.0);
    assert_eq!(o.flags[1] & SATURATED, SATURATED);
    assert_eq!(o.confidence[1], 0.0);

    // The full profile, noise and all: a white target facing the camera at
    // 0.2 m (amplitude 25) saturates; the same target at 1.5 m does not.
    let camera = p.camera();
    let mut l = LightImage::zeros(camera.width, camera.height);
    let (near, far) = (71 * 176 + 87, 71 * 176 + 30);
    put(&mut l, near, 1.0 / 0.04, 0.2, 1.0 / 0.04, F20);
    put(&mut l, far, 1.0 / 2.25, 1.5, 1.0 / 2.25, F20);
    let o = read_out(&p.sensor, p.modulation_hz, &camera, &l, 5, 0);
    assert_eq!(o.flags[near] & SATURATED, SATURATED);
    assert_eq!(o.confidence[near], 0.0);
    assert_eq!(o.flags[far] & SATURATED, 0);
    assert!(o.confidence[far] > 0.0);
}

#[test]
fn dark_pixels_are_flagged() {
    // sr3000 gate: 500 counts; amplitude counts = R T m a / e_per_count.
    let p = sr3000();
    let mut cfg = p.sensor.clone();
    cfg.noise.enabled = false;
    cfg.psf.enabled = false;
    cfg.vignetting.enabled = false;
    cfg.emitter_pattern.enabled = false;
    cfg.fpn.enabled = false;
    cfg.wiggling.enabled = false;
    let r = &cfg.radiometry;
    let a500 = 500.0 * r.electrons_per_count / (r.electrons_per_unit() * r.demodulation_contrast);
    let mut l = LightImage::zeros(2, 1);
    put(&mut l, 0, 0.9 * a500, 2.0, 0.9 * a500, F20);
    put(&mut l, 1, 1.1 * a500, 2.0, 1.1 * a500, F20);
    let o = read_out(&cfg, F20, &cam(2, 1), &l, 0, 0);
    assert!((o.amplitude[1] as f64 - 550.0).abs() < 1.0, "{}", o.amplitude[1]);
    assert_eq!((o.flags[0], o.confidence[0]), (DARK, 0.0));
    assert_eq!(o.flags[1], 0);
    assert!(o.confidence[1] > 0.0);
}

#[test]
fn confidence_grades_by_the_predicted_noise() {
    // Noise on, grading on: confidence = min(1, sigma_ref / sigma_law)
    // with sigma_law of the pixel's own A and B (ideal radiometry: counts
    // are electrons). sigma_ref = 1 cm; A = 1000, B = 2000 e-: sigma_law =
    // 1.19284 * sqrt(2000) / (sqrt(2) 1000) = 3.77 cm -> confidence 0.265;
    // its measured A, B are noisy by ~3 %, tolerance 10 %.
    let mut cfg = SensorConfig::default();
    cfg.radiometry.demodulation_contrast = 0.5;
    cfg.noise.enabled = true;
    cfg.confidence = Confidence { enabled: true, min_amplitude_counts: 10.0, sigma_ref_m: 0.01 };
    let mut l = LightImage::zeros(1, 1);
    put(&mut l, 0, 2000.0, 3.0, 2000.0, F20);
    let o = read_out(&cfg, F20, &cam(1, 1), &l, 9, 0);
    let sigma = C / (4.0 * PI * F20) * 2000f64.sqrt() / (2f64.sqrt() * 1000.0);
    let expect = 0.01 / sigma;
    assert!((o.confidence[0] as f64 / expect - 1.0).abs() < 0.1, "{} vs {expect}", o.confidence[0]);
}

#[test]
fn wiggling_is_periodic_in_c_over_8f_with_the_derived_amplitude() {
    let dmax = C / (2.0 * F20);
    let period = C / (8.0 * F20);
    let k = C / (4.0 * PI * F20); // metres per radian of phase
    let n = 4000;
    let errors = |h3: f64, h5: f64| -> Vec<f64> {
        // DC = 2 |C|: the taps B + A g stay positive (with DC = |C| the
        // harmonics would push g below -1 and the taps would clip at 0).
        let cfg = SensorConfig { wiggling: Wiggling { enabled: true, h3, h5, h7: 0.0 }, ..Default::default() };
        let mut l = LightImage::zeros(n, 1);
        let truth: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * dmax / n as f64).collect();
        for (p, &d) in truth.iter().enumerate() {
            put(&mut l, p, 1.0, d, 2.0, F20);
        }
        let o = read_out(&cfg, F20, &cam(n, 1), &l, 0, 0);
        (0..n).map(|p| wrapped_diff(o.range[p] as f64, truth[p], F20)).collect()
    };
    // One harmonic: the phase error is arg(1 + h e^{-4 i phi}); the largest
    // angle of 1 + h e^{i t} is exactly asin(h). Tolerance 20 um: f32
    // ranges (0.5 um) and the 4000-sample grid (peak missed by at most
    // (pi/500)^2/2 of its height, 2 um of 6 cm).
    let h3 = 0.05;
    let e = errors(h3, 0.0);
    let peak = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let expect = k * h3.asin();
    assert!((peak - expect).abs() < 2e-5, "peak {peak} vs {expect}");
    // Periodic with period c/(8f): n/4 samples.
    let q = n / 4;
    assert!((q as f64 * dmax / n as f64 - period).abs() < 1e-12);
    for i in 0..n - q {
        assert!((e[i + q] - e[i]).abs() < 2e-6, "{i}: {} vs {}", e[i + q], e[i]);
    }
    // ... and not with half that period (a test that the period is not
    // shorter): the error changes sign over c/(16f).
    assert!(e.iter().zip(e.iter().skip(q / 2)).any(|(a, b)| (a - b).abs() > expect));
    // Two harmonics: to first order the error is (h5 - h3) sin(4 phi) k;
    // the second-order term is at most |h3 + h5|^2 / 2 rad.
    let (h3, h5) = (0.02, 0.01);
    let e = errors(h3, h5);
    let bound = k * (h3 + h5) * (h3 + h5) / 2.0 + 2e-6;
    for (i, &ei) in e.iter().enumerate().step_by(37) {
        let d = (i as f64 + 0.5) * dmax / n as f64;
        let phi = 4.0 * PI * F20 * d / C;
        let first = k * (h5 - h3) * (4.0 * phi).sin();
        assert!((ei - first).abs() < bound, "{d}: {ei} vs {first}");
    }
}

/// The PSF kernel written out from its documented formulas, independent of
/// psf/: weight_l(q) K_l(p - q).
fn kernel_direct(cfg: &Psf, rho2_q: f64, dx: i64, dy: i64) -> f64 {
    let s = cfg.core.width_px;
    let g1 = |n: i64| (-((n * n) as f64) / (2.0 * s * s)).exp();
    let z: f64 = (-200..=200).map(g1).sum();
    let core = g1(dx) * g1(dy) / (z * z);
    let t = cfg.tail.width_px;
    let tail = (1.0 + ((dx * dx + dy * dy) as f64) / (t * t)).powf(-1.5) / (2.0 * PI * t * t);
    let wc = cfg.core.weight + (cfg.core.weight_edge - cfg.core.weight) * rho2_q;
    let wt = cfg.tail.weight + (cfg.tail.weight_edge - cfg.tail.weight) * rho2_q;
    wc * core + wt * tail
}

fn rho2(w: usize, h: usize, x: usize, y: usize) -> f64 {
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / (cx * cx + cy * cy)
}

fn test_psf() -> Psf {
    Psf {
        enabled: true,
        core: psf::PsfLobe { weight: 0.05, weight_edge: 0.1, width_px: 1.2 },
        tail: psf::PsfLobe { weight: 0.04, weight_edge: 0.02, width_px: 4.0 },
    }
}

/// Direct O(N^2) scattering of one component.
fn scatter_direct(cfg: &Psf, w: usize, h: usize, x: &[f64]) -> (Vec<f64>, f64) {
    let mut out = vec![0.0; w * h];
    let mut lost = 0.0;
    for qy in 0..h {
        for qx in 0..w {
            let q = qy * w + qx;
            let r2 = rho2(w, h, qx, qy);
            let wq =
                cfg.core.weight + cfg.tail.weight + (cfg.core.weight_edge - cfg.core.weight + cfg.tail.weight_edge - cfg.tail.weight) * r2;
            out[q] += (1.0 - wq) * x[q];
            let mut landed = 0.0;
            for py in 0..h {
                for px in 0..w {
                    let k = kernel_direct(cfg, r2, px as i64 - qx as i64, py as i64 - qy as i64);
                    out[py * w + px] += k * x[q];
                    landed += k;
                }
            }
            lost += (wq - landed) * x[q];
        }
    }
    (out, lost)
}

#[test]
fn psf_by_fft_equals_the_direct_sum_and_keeps_energy() {
    let (w, h) = (24, 18);
    let cfg = test_psf();
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let mut l = LightImage::zeros(w, h);
    for p in 0..w * h {
        let a = r.random::<f64>().powi(3) * 10.0;
        let phi = r.random::<f64>() * 2.0 * PI;
        l.re[p] = a * phi.cos();
        l.im[p] = -a * phi.sin();
        l.dc[p] = a * (1.0 + r.random::<f64>());
    }
    let model = psf::PsfModel::new(&cfg, w, h, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let mut m = l.clone();
    let st = model.apply(&mut m);
    for (c, (x, y)) in [(&l.re, &m.re), (&l.im, &m.im), (&l.dc, &m.dc)].into_iter().enumerate() {
        let (direct, lost) = scatter_direct(&cfg, w, h, x);
        let scale = x.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        // f32 FFTs: rounding of order 1e-7 of the largest value (3e-9
        // observed: the scattered part is a few % of it); tolerance 1e-6.
        for p in 0..w * h {
            assert!((y[p] - direct[p]).abs() < 1e-6 * scale, "component {c} pixel {p}: {} vs {}", y[p], direct[p]);
        }
        // Bookkeeping: what stays + what is lost = what came in.
        let sum_in: f64 = x.iter().sum();
        let sum_out: f64 = y.iter().sum();
        let total = x.iter().map(|v| v.abs()).sum::<f64>();
        assert!((sum_out + st.lost[c] - sum_in).abs() < 1e-5 * total, "component {c}");
        assert!((st.lost[c] - lost).abs() < 1e-5 * total, "component {c}: lost {} vs {lost}", st.lost[c]);
        assert!(lost.abs() > 1e-3 * total.abs() || c < 2, "a test image that loses nothing proves nothing");
        let removed: f64 = (0..w * h).map(|q| model.scattered_fraction(q) * x[q]).sum();
        assert!((st.removed[c] - removed).abs() < 1e-9 * total);
    }
}

#[test]
fn a_bright_near_object_pulls_dim_far_pixels_closer_as_the_kernel_predicts() {
    // Two-level image: a bright square at 0.5 m (white: amplitude 4) in
    // front of a dim wall at 3 m (albedo 0.3: amplitude 0.033). Prediction
    // from the direct sum of the documented kernel; read-out with PSF only.
    let (w, h) = (48, 36);
    let cfg = SensorConfig { psf: test_psf(), ..Default::default() };
    let mut l = LightImage::zeros(w, h);
    let bright = |x: usize, y: usize| (18..30).contains(&x) && (12..24).contains(&y);
    for y in 0..h {
        for x in 0..w {
            let (a, d) = if bright(x, y) { (4.0, 0.5) } else { (0.3 / 9.0, 3.0) };
            put(&mut l, y * w + x, a, d, a, F20);
        }
    }
    let o = read_out(&cfg, F20, &cam(w, h), &l, 0, 0);
    let mut shifts = Vec::new();
    for (x, y) in [(17, 18), (15, 18), (12, 18), (6, 18), (0, 0), (40, 30)] {
        let p = y * w + x;
        let (mut re, mut im) = (0.0, 0.0);
        let wq: f64 = {
            let r2 = rho2(w, h, x, y);
            cfg.psf.core.weight
                + cfg.psf.tail.weight
                + (cfg.psf.core.weight_edge - cfg.psf.core.weight + cfg.psf.tail.weight_edge - cfg.psf.tail.weight) * r2
        };
        re += (1.0 - wq) * l.re[p];
        im += (1.0 - wq) * l.im[p];
        for qy in 0..h {
            for qx in 0..w {
                let k = kernel_direct(&cfg.psf, rho2(w, h, qx, qy), x as i64 - qx as i64, y as i64 - qy as i64);
                re += k * l.re[qy * w + qx];
                im += k * l.im[qy * w + qx];
            }
        }
        let predicted = range_of_phase(phase_of(re, im), F20);
        let got = o.range[p] as f64;
        // f32 FFT rounding, of order 1e-7 of the bright signal's scattered
        // part, is 1e-5 of a dim pixel's signal at most: 1e-5 rad, 12 um
        // (0.2 um observed); tolerance 20 um.
        assert!((got - predicted).abs() < 2e-5, "({x},{y}): {got} vs {predicted}");
        shifts.push(predicted - 3.0);
    }
    // reads closer, the more so the nearer the bright object
    assert!(shifts.iter().all(|&s| s < -0.01), "{shifts:?}");
    assert!(shifts[0] < shifts[1] && shifts[1] < shifts[2] && shifts[2] < shifts[3], "{shifts:?}");
    // bright pixels themselves barely move (their own light dominates)
    let pb = 18 * w + 24;
    assert!((o.range[pb] as f64 - 0.5).abs() < 0.005, "{}", o.range[pb]);
}

#[test]
fn fixed_pattern_shifts_range_by_the_offset_map_and_scales_amplitude() {
    let (w, h) = (40, 30);
    let cfg = SensorConfig {
        fpn: Fpn {
            enabled: true,
            seed: 4,
            offset_smooth_m: 0.01,
            offset_radial_m: 0.02,
            offset_pixel_m: 0.005,
            gain_smooth: 0.03,
            gain_pixel: 0.01,
        },
        ..Default::default()
    };
    let camera = cam(w, h);
    let maps = fpn::FpnMaps::generate(&cfg.fpn, w, h, camera.cx, camera.cy);
    let mut l = LightImage::zeros(w, h);
    for p in 0..w * h {
        put(&mut l, p, 0.5, 2.0, 0.5, F20);
    }
    let o = read_out(&cfg, F20, &camera, &l, 0, 0);
    for p in 0..w * h {
        assert!((o.range[p] as f64 - (2.0 + maps.offset_m[p])).abs() < 2e-6, "{p}");
        assert!((o.amplitude[p] as f64 - 0.5 * maps.gain[p]).abs() < 1e-6, "{p}");
    }
}

#[test]
fn vignetting_and_emitter_pattern_follow_cos_powers_of_the_field_angle() {
    let (w, h) = (176, 144);
    let mut cfg = SensorConfig::default();
    cfg.vignetting.enabled = true;
    cfg.emitter_pattern = EmitterPattern { enabled: true, exponent: 2.0 };
    cfg.ambient = Ambient { enabled: true, level: 0.1 };
    let mut l = LightImage::zeros(w, h);
    for p in 0..w * h {
        put(&mut l, p, 1.0, 1.0, 1.0, F20);
    }
    let o = read_out(&cfg, F20, &cam(w, h), &l, 0, 0);
    // Corner (0, 0): tan(theta) = hypot(87.5, 71.5) / 200.
    let c = (87.5f64.hypot(71.5) / 200.0).atan().cos();
    assert!((o.amplitude[0] as f64 - c.powi(6)).abs() < 1e-6);
    // ambient passes the lens but did not come from the emitter
    assert!((o.intensity[0] as f64 - (c.powi(6) + 0.1 * c.powi(4))).abs() < 1e-6);
}

fn sr3000_scene(w: usize, h: usize) -> LightImage {
    // A tilted wall and a bright near box: all of the sensor's stages have
    // something to do.
    let mut l = LightImage::zeros(w, h);
    for y in 0..h {
        for x in 0..w {
            let (a, d) = if (70..100).contains(&x) && (50..80).contains(&y) {
                (1.0 / 0.16, 0.4)
            } else {
                let d = 1.0 + 3.0 * x as f64 / w as f64;
                (0.5 / (d * d), d)
            };
            put(&mut l, y * w + x, a, d, a, F20);
        }
    }
    l
}

#[test]
fn same_seed_same_bytes() {
    let p = sr3000();
    let camera = p.camera();
    let mut cfg = p.sensor.clone();
    cfg.write_taps = true;
    let l = sr3000_scene(camera.width, camera.height);
    let a = read_out(&cfg, p.modulation_hz, &camera, &l, 7, 3);
    let b = Sensor::new(&cfg, p.modulation_hz, &camera).read_out(&l, 7, 3);
    let bytes = |o: &SensorOutput| {
        let mut v: Vec<u8> = Vec::new();
        for ch in [&o.range, &o.amplitude, &o.intensity, &o.confidence] {
            v.extend(ch.iter().flat_map(|x| x.to_le_bytes()));
        }
        for t in o.taps.as_ref().unwrap() {
            v.extend(t.iter().flat_map(|x| x.to_le_bytes()));
        }
        v.extend(&o.flags);
        v
    };
    assert_eq!(bytes(&a), bytes(&b));
    let c = read_out(&cfg, p.modulation_hz, &camera, &l, 8, 3);
    let d = read_out(&cfg, p.modulation_hz, &camera, &l, 7, 4);
    assert_ne!(bytes(&a), bytes(&c));
    assert_ne!(bytes(&a), bytes(&d));
    // taps in counts demodulate to the delivered amplitude
    let t = a.taps.as_ref().unwrap();
    let q = 10 * camera.width + 10;
    let amp = 0.5 * ((t[0][q] - t[2][q]) as f64).hypot((t[1][q] - t[3][q]) as f64);
    assert!((amp - a.amplitude[q] as f64).abs() < 1e-3 * amp.max(1.0));
}

#[test]
fn per_tap_lights_equal_to_one_light_give_the_static_read_out() {
    let p = sr3000();
    let camera = p.camera();
    let l = sr3000_scene(camera.width, camera.height);
    let s = Sensor::new(&p.sensor, p.modulation_hz, &camera);
    let a = s.read_out(&l, 1, 2);
    let b = s.read_out_taps([&l, &l, &l, &l], 1, 2);
    assert_eq!(a, b);
}

#[test]
fn builtin_profiles_load_and_every_defect_is_on() {
    for (name, dmax) in [("sr3000", 7.494_811), ("sr4000", 4.996_540)] {
        let p = CameraProfile::load(name, &[]).unwrap();
        assert!((p.ambiguity_range_m() - dmax).abs() < 1e-5, "{name}");
        let s = &p.sensor;
        assert!(s.noise.enabled && s.saturation.enabled && s.quantization.enabled && s.wiggling.enabled);
        assert!(s.fpn.enabled && s.psf.enabled && s.multipath.enabled && s.subpixel.enabled);
        assert!(s.motion.enabled && s.vignetting.enabled && s.emitter_pattern.enabled && s.confidence.enabled);
        // overrides reach the sensor tables
        let q = CameraProfile::load(name, &["sensor.psf.enabled=false".into(), "sensor.multipath.bounces=2".into()]).unwrap();
        assert!(!q.sensor.psf.enabled);
        assert_eq!(q.sensor.multipath.bounces, 2);
    }
    let e = CameraProfile::load("sr3000", &["sensor.psf.core.weight=2.0".into()]).unwrap_err();
    assert!(e.to_string().contains("sensor.psf.core.weight"), "{e}");
}

#[test]
fn sr3000_reads_realistic_counts_and_noise() {
    // The grasping paper V.A: about 8 mm range noise at 1.5 m; the pipe-navigation paper keeps pixels
    // of amplitude above 500 counts. A white wall at 1.5 m on the axis:
    // predicted sigma from the profile's numbers must be 8 mm within 10 %
    // (read noise adds 3 %), and its amplitude must be well above 500.
    let p = sr3000();
    let camera = p.camera();
    let mut cfg = p.sensor.clone();
    cfg.psf.enabled = false;
    cfg.fpn.enabled = false;
    cfg.wiggling.enabled = false;
    let mut l = LightImage::zeros(camera.width, camera.height);
    let c = 71 * camera.width + 87;
    put(&mut l, c, 1.0 / 2.25, 1.5, 1.0 / 2.25, F20);
    let s = Sensor::new(&cfg, p.modulation_hz, &camera);
    let frames = 400;
    let (mut s1, mut s2, mut amp) = (0.0, 0.0, 0.0);
    for f in 0..frames {
        let o = s.read_out(&l, 0, f);
        let d = o.range[c] as f64 - 1.5;
        s1 += d;
        s2 += d * d;
        amp += o.amplitude[c] as f64;
    }
    let k = frames as f64;
    let sigma = ((s2 - s1 * s1 / k) / (k - 1.0)).sqrt();
    // 400 frames: sample sigma within 3.5 % (1 s.e.); tolerance 15 %.
    assert!((sigma - 0.008).abs() < 0.15 * 0.008, "sigma {sigma}");
    assert!(amp / k > 5000.0, "amplitude {}", amp / k);
}

#[test]
fn sr3000_frame_of_a_straight_pipe_through_the_renderer() {
    // End to end through the renderer's one call site: a closed 40 cm pipe
    // 4 m long, camera on the axis. Ideal: confidence 1 wherever a surface
    // is hit. sr3000: near pixels read valid, within the defects' combined
    // size of the truth (fixed pattern ~ 2-3 cm, wiggling 3.6 cm, noise
    // ~1 cm, PSF smearing a few cm: 15 cm is well beyond that and far below
    // the 7.5 m of a wrong wrap or a nonsense reading).
    let text = r#"
format = "tofpipe-scene"
version = 1
name = "t"
seed = 3
[[nodes]]
id = "a"
position = [0.0, 0.0, 0.0]
[[nodes]]
id = "b"
position = [4.0, 0.0, 0.0]
end = "closed"
[[pipes]]
id = "p"
from = "a"
to = "b"
[trajectory]
route = ["a", "b"]
speed_mps = 0.3
fps = 10.0
start_m = 0.5
end_m = 0.6
"#;
    let scene = crate::scene::Scene::parse(text, std::path::Path::new("t.toml")).unwrap();
    for name in ["ideal", "sr3000"] {
        let prof = CameraProfile::load(name, &[]).unwrap();
        let r = crate::render::Renderer::new(&scene, prof).unwrap();
        let out = r.render(0, 3).unwrap();
        let f = &out.frame;
        let (range, gt, conf) = (f.channel("range").unwrap(), f.channel("gt.range").unwrap(), f.channel("confidence").unwrap());
        let mut near = 0usize;
        let mut good = 0usize;
        let mut err = 0.0;
        for p in 0..range.len() {
            assert!(range[p].is_finite() && conf[p].is_finite() && (0.0..=1.0).contains(&conf[p]));
            if name == "ideal" && gt[p] > 0.0 {
                assert_eq!(conf[p], 1.0);
            }
            if gt[p] > 0.3 && gt[p] < 1.2 {
                near += 1;
                if conf[p] > 0.0 {
                    good += 1;
                    err += (range[p] - gt[p]).abs() as f64;
                }
            }
        }
        assert!(near > 1000, "{name}: {near}");
        assert!(good as f64 > 0.9 * near as f64, "{name}: {good} of {near} valid");
        let mean = err / good as f64;
        assert!(mean < if name == "ideal" { 1e-3 } else { 0.15 }, "{name}: mean error {mean}");
    }
}
/// A pipe-like 176 x 144 light image: amplitude rising as the cube of the
/// distance from the centre (near walls at the edges), a bright near box.
fn pipe_like(w: usize, h: usize) -> LightImage {
    let mut l = LightImage::zeros(w, h);
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    for y in 0..h {
        for x in 0..w {
            let r = ((x as f64 - cx).hypot(y as f64 - cy) / cx.hypot(cy)).max(0.05);
            let (a, d) = if (70..100).contains(&x) && (50..80).contains(&y) { (6.25, 0.4) } else { (12.5 * r * r * r, 0.2 / r) };
            put(&mut l, y * w + x, a, d, a, F20);
        }
    }
    l
}

#[test]
fn binned_tail_matches_the_full_resolution_tail() {
    // The sr3000 tail (s = 15 px) is evaluated on 2 x 2 bins; the same
    // operator at full resolution (b = 1, checked against the direct sum
    // by psf_by_fft_equals_the_direct_sum_and_keeps_energy) is the
    // reference. What is left after the blur correction is the fourth-order
    // interpolation error, ~ (b / s)^4 relative (0.57 % observed at the
    // worst pixel, at the image border); tolerance 1 %. With 4 x 4 bins the
    // same image is off by 4.6 %, which is why 15 px gets 2 x 2 bins.
    let (w, h) = (176, 144);
    let cfg = Psf {
        enabled: true,
        core: psf::PsfLobe { weight: 0.0, weight_edge: 0.0, width_px: 1.0 },
        tail: psf::PsfLobe { weight: 0.01, weight_edge: 0.02, width_px: 15.0 },
    };
    assert_eq!(psf::tail_bin(15.0, w, h), 2);
    let l = pipe_like(w, h);
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let scattered = |b: usize| {
        let m = psf::PsfModel::with_tail_bin(&cfg, w, h, cx, cy, b);
        let mut o = l.clone();
        let st = m.apply(&mut o);
        let s: Vec<(f64, f64)> = (0..w * h)
            .map(|p| {
                let keep = 1.0 - m.scattered_fraction(p);
                (o.re[p] - keep * l.re[p], o.im[p] - keep * l.im[p])
            })
            .collect();
        (s, st)
    };
    let (full, st1) = scattered(1);
    let worst = |b: usize| {
        let (binned, st) = scattered(b);
        // the same light removed; the light lost beyond the sensor agrees
        // as well as the light kept does
        for k in 0..3 {
            assert!((st.removed[k] - st1.removed[k]).abs() <= 1e-12 * st1.removed[k].abs().max(1.0));
            assert!(
                (st.lost[k] - st1.lost[k]).abs() < 0.01 * st1.lost[k].abs() + 1e-9,
                "b {b} component {k}: {} vs {}",
                st.lost[k],
                st1.lost[k]
            );
        }
        full.iter().zip(&binned).map(|(a, b)| (a.0 - b.0).hypot(a.1 - b.1) / a.0.hypot(a.1)).fold(0.0f64, f64::max)
    };
    let (w2, w4) = (worst(2), worst(4));
    assert!(w2 < 0.01, "2 x 2 bins: worst pixel {w2}");
    assert!(w4 > 2.0 * w2, "4 x 4 bins should be visibly coarser: {w4} vs {w2}");
}

#[test]
fn binned_psf_equals_its_direct_sum_and_keeps_energy() {
    // The FFT, splatting and spreading against the direct O(N^2) sum of
    // the documented kernel h(p, q) (PsfModel::kernel), with the tail on
    // 2 x 2 bins of a 24 x 18 image.
    let (w, h) = (24, 18);
    let cfg = Psf {
        enabled: true,
        core: psf::PsfLobe { weight: 0.05, weight_edge: 0.1, width_px: 1.2 },
        tail: psf::PsfLobe { weight: 0.04, weight_edge: 0.02, width_px: 8.0 },
    };
    let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(12);
    let mut l = LightImage::zeros(w, h);
    for p in 0..w * h {
        let a = r.random::<f64>().powi(3) * 10.0;
        put(&mut l, p, a, r.random::<f64>() * 7.0, a * (1.0 + r.random::<f64>()), F20);
    }
    let model = psf::PsfModel::with_tail_bin(&cfg, w, h, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0, 2);
    assert_eq!(model.tail_bin(), 2);
    let mut m = l.clone();
    let st = model.apply(&mut m);
    for (c, (x, y)) in [(&l.re, &m.re), (&l.im, &m.im), (&l.dc, &m.dc)].into_iter().enumerate() {
        let scale = x.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let mut lost = 0.0;
        for (q, xq) in x.iter().enumerate() {
            let landed: f64 = (0..w * h).map(|p| model.kernel((p % w, p / w), (q % w, q / w))).sum();
            lost += (model.scattered_fraction(q) - landed) * xq;
        }
        for p in 0..w * h {
            let direct: f64 = (1.0 - model.scattered_fraction(p)) * x[p]
                + (0..w * h).map(|q| model.kernel((p % w, p / w), (q % w, q / w)) * x[q]).sum::<f64>();
            // f32 FFTs and f32 core pass: rounding of order 1e-7 of the
            // largest value; tolerance 1e-6.
            assert!((y[p] - direct).abs() < 1e-6 * scale, "component {c} pixel {p}: {} vs {direct}", y[p]);
        }
        let total = x.iter().map(|v| v.abs()).sum::<f64>();
        let (sum_in, sum_out): (f64, f64) = (x.iter().sum(), y.iter().sum());
        assert!((sum_out + st.lost[c] - sum_in).abs() < 1e-5 * total, "component {c}");
        assert!((st.lost[c] - lost).abs() < 1e-5 * total, "component {c}: lost {} vs {lost}", st.lost[c]);
    }
}
