//! The read-out: the image-space stages (emitter pattern, ambient,
//! vignetting, PSF) on the whole light image, then per pixel the fixed
//! pattern, electrons, taps, noise, ADC, demodulation and confidence.
//!
//! A [`Sensor`] holds everything that depends only on the configuration and
//! the camera (gain maps, fixed patterns, the PSF operator and its FFT
//! plans); [`read_out`] keeps the last few sensors it built, so calling it
//! once per frame costs the per-frame work only.

use super::fpn::FpnMaps;
use super::noise::{POISSON_EXACT_BELOW, normal, pixel_rng, shot};
use super::psf::{PsfModel, PsfStats};
use super::taps::{demodulate, tap_means};
use super::trig;
use super::vignetting::cos_power_gains;
use super::{LightImage, SensorConfig, SensorOutput, phase_of, range_of_phase};
use crate::lanes::{F4, M4, lanes};
use rayon::prelude::*;
use std::borrow::Cow;
use std::f64::consts::{PI, SQRT_2, TAU};
use std::sync::{Arc, Mutex};
use tofpipe_core::camera::CameraModel;

/// Fixed pattern per pixel: response gain and `(cos, sin)` of the phase
/// delay.
type FpnPixels = (Vec<f64>, Vec<(f64, f64)>);

/// A configured sensor for one camera.
#[derive(Debug)]
pub struct Sensor {
    cfg: SensorConfig,
    modulation_hz: f64,
    camera: CameraModel,
    /// Gain on the camera's own light: emitter pattern times lens fall-off.
    own_gain: Option<Vec<f64>>,
    /// Ambient light reaching each pixel: level times lens fall-off.
    ambient: Option<Vec<f64>>,
    fpn: Option<FpnPixels>,
    psf: Option<PsfModel>,
}

/// One pixel's results.
#[derive(Debug, Clone, Copy, Default)]
struct PixelOut {
    range: f32,
    amplitude: f32,
    intensity: f32,
    confidence: f32,
    flags: u8,
    taps: [f32; 4],
}

impl Sensor {
    /// Builds the sensor (`cfg` is assumed valid: [`SensorConfig::validate`]).
    pub fn new(cfg: &SensorConfig, modulation_hz: f64, camera: &CameraModel) -> Sensor {
        let (w, h) = (camera.width, camera.height);
        let rays_z: Vec<f64> = if cfg.emitter_pattern.enabled || cfg.vignetting.enabled {
            camera.pixel_rays().iter().map(|r| r.z).collect()
        } else {
            Vec::new()
        };
        let n = camera.len();
        let lens = if cfg.vignetting.enabled { cos_power_gains(&rays_z, cfg.vignetting.exponent) } else { vec![1.0; n] };
        let own_gain = (cfg.emitter_pattern.enabled || cfg.vignetting.enabled).then(|| {
            let emit = if cfg.emitter_pattern.enabled { cos_power_gains(&rays_z, cfg.emitter_pattern.exponent) } else { vec![1.0; n] };
            emit.iter().zip(&lens).map(|(e, l)| e * l).collect()
        });
        let level = cfg.ambient.level();
        let ambient = (level != 0.0).then(|| lens.iter().map(|l| level * l).collect());
        let fpn = cfg.fpn.enabled.then(|| {
            let maps = FpnMaps::generate(&cfg.fpn, w, h, camera.cx, camera.cy);
            // range offset o -> phase delay 4 pi f o / c
            let k = 4.0 * PI * modulation_hz / crate::profile::C;
            let rot = maps.offset_m.iter().map(|&o| ((k * o).cos(), (k * o).sin())).collect();
            (maps.gain, rot)
        });
        let psf = cfg.psf.enabled.then(|| PsfModel::new(&cfg.psf, w, h, camera.cx, camera.cy));
        Sensor { cfg: cfg.clone(), modulation_hz, camera: camera.clone(), own_gain, ambient, fpn, psf }
    }

    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// The PSF operator, when scattering is on.
    pub fn psf_model(&self) -> Option<&PsfModel> {
        self.psf.as_ref()
    }

    /// The image-space stages: emitter pattern, ambient light, vignetting,
    /// PSF scattering. Returns the light that reaches the pixels, and the
    /// PSF's bookkeeping when it ran.
    pub fn optics(&self, light: &LightImage) -> (LightImage, Option<PsfStats>) {
        let mut l = light.clone();
        self.apply_gains(&mut l);
        let stats = self.psf.as_ref().map(|p| p.apply(&mut l));
        (l, stats)
    }

    fn apply_gains(&self, l: &mut LightImage) {
        if let Some(g) = &self.own_gain {
            for (i, &gi) in g.iter().enumerate() {
                l.re[i] *= gi;
                l.im[i] *= gi;
                l.dc[i] *= gi;
            }
        }
        if let Some(a) = &self.ambient {
            l.dc.iter_mut().zip(a).for_each(|(d, a)| *d += a);
        }
    }

    /// The light handed to the pixel stage. Without PSF scattering the
    /// gains are applied per pixel there (no copy of the image); with it,
    /// here, before the scattering.
    fn staged<'a>(&self, light: &'a LightImage) -> Cow<'a, LightImage> {
        assert_eq!((light.width, light.height), (self.camera.width, self.camera.height), "light image and camera sizes differ");
        match &self.psf {
            None => Cow::Borrowed(light),
            Some(_) => Cow::Owned(self.optics(light).0),
        }
    }

    /// Reads out one frame of a static scene: all four taps see the same
    /// light. Deterministic in `(seed, frame_index)`.
    pub fn read_out(&self, light: &LightImage, seed: u64, frame_index: u64) -> SensorOutput {
        let l = self.staged(light);
        self.pixels(&[l.as_ref()], seed, frame_index)
    }

    /// Reads out one frame whose taps were integrated one after another
    /// (`sensor.motion`): tap `k` sees `lights[k]`.
    pub fn read_out_taps(&self, lights: [&LightImage; 4], seed: u64, frame_index: u64) -> SensorOutput {
        let ls: Vec<Cow<LightImage>> = lights.iter().map(|l| self.staged(l)).collect();
        let refs: Vec<&LightImage> = ls.iter().map(|c| c.as_ref()).collect();
        self.pixels(&refs, seed, frame_index)
    }

    fn pixels(&self, lights: &[&LightImage], seed: u64, frame_index: u64) -> SensorOutput {
        let n = self.camera.len();
        let write_taps = self.cfg.write_taps;
        let tn = if write_taps { n } else { 0 };
        let mut o = SensorOutput {
            range: vec![0.0; n],
            amplitude: vec![0.0; n],
            intensity: vec![0.0; n],
            confidence: vec![0.0; n],
            flags: vec![0; n],
            taps: None,
            electrons_per_count: self.cfg.radiometry.electrons_per_count,
        };
        let mut taps: [Vec<f32>; 4] = std::array::from_fn(|_| vec![0.0; tn]);
        // Blocks of rows, each with its slices of every output channel.
        let block = self.camera.width.max(1) * 8;
        let mut jobs = Vec::with_capacity(n.div_ceil(block));
        {
            let (mut r, mut a, mut i, mut c, mut f) =
                (&mut o.range[..], &mut o.amplitude[..], &mut o.intensity[..], &mut o.confidence[..], &mut o.flags[..]);
            let [t0, t1, t2, t3] = &mut taps;
            let mut t: [&mut [f32]; 4] = [&mut t0[..], &mut t1[..], &mut t2[..], &mut t3[..]];
            let mut start = 0;
            while start < n {
                let len = block.min(n - start);
                let (r0, r1) = std::mem::take(&mut r).split_at_mut(len);
                let (a0, a1) = std::mem::take(&mut a).split_at_mut(len);
                let (i0, i1) = std::mem::take(&mut i).split_at_mut(len);
                let (c0, c1) = std::mem::take(&mut c).split_at_mut(len);
                let (f0, f1) = std::mem::take(&mut f).split_at_mut(len);
                let tl = if write_taps { len } else { 0 };
                let mut tj: [&mut [f32]; 4] = Default::default();
                for k in 0..4 {
                    let (x0, x1) = std::mem::take(&mut t[k]).split_at_mut(tl);
                    tj[k] = x0;
                    t[k] = x1;
                }
                (r, a, i, c, f) = (r1, a1, i1, c1, f1);
                jobs.push((start, r0, a0, i0, c0, f0, tj));
                start += len;
            }
        }
        let (single, defects) = (lights.len() == 1 && !write_taps, self.cfg.tap_defects());
        jobs.into_par_iter().for_each(|(start, r, a, i, c, f, mut t)| {
            if single {
                let mut out = ExactOut { range: r, amplitude: a, intensity: i, confidence: c, flags: f };
                if defects {
                    noisy_block(self, lights[0], start, seed, frame_index, &mut out);
                } else {
                    exact_block(self, lights[0], start, &mut out);
                }
                return;
            }
            for j in 0..r.len() {
                let px = self.pixel(lights, start + j, seed, frame_index);
                r[j] = px.range;
                a[j] = px.amplitude;
                i[j] = px.intensity;
                c[j] = px.confidence;
                f[j] = px.flags;
                if write_taps {
                    for (k, tk) in t.iter_mut().enumerate() {
                        tk[j] = px.taps[k];
                    }
                }
            }
        });
        if write_taps {
            o.taps = Some(taps);
        }
        o
    }

    /// Range noise predicted by the noise law of this tap model
    /// ([`super::noise`]) for amplitude `a_e` and offset `b_e` electrons.
    pub fn predicted_sigma_m(&self, a_e: f64, b_e: f64) -> f64 {
        if !self.cfg.noise.enabled {
            return 0.0;
        }
        let e = self.cfg.radiometry.electrons_per_count;
        let mut s2 = self.cfg.noise.read_noise_e.powi(2);
        if self.cfg.quantization.enabled {
            s2 += e * e / 12.0;
        }
        let shot_b = if self.cfg.noise.shot { b_e } else { 0.0 };
        crate::profile::C / (4.0 * PI * self.modulation_hz) * (shot_b + s2).sqrt() / (SQRT_2 * a_e)
    }

    #[inline]
    fn pixel(&self, lights: &[&LightImage], p: usize, seed: u64, frame_index: u64) -> PixelOut {
        let cfg = &self.cfg;
        let rt = cfg.radiometry.electrons_per_unit();
        let m = cfg.radiometry.demodulation_contrast;
        let e = cfg.radiometry.electrons_per_count;
        let h = cfg.wiggling.weights();
        let (g, (rc, rs)) = match &self.fpn {
            Some((gain, rot)) => (gain[p], rot[p]),
            None => (1.0, (1.0, 0.0)),
        };
        let single = lights.len() == 1;
        let exact = single && !cfg.tap_defects();
        let mut mu = [0.0f64; 4];
        // (a, b, re, im) of the last light, for the exact path
        let mut last = (0.0, 0.0, 0.0, 0.0);
        let gains = self.psf.is_none();
        for (k, l) in lights.iter().enumerate() {
            let (mut re0, mut im0, mut dc0) = (l.re[p], l.im[p], l.dc[p]);
            if gains {
                if let Some(g) = &self.own_gain {
                    re0 *= g[p];
                    im0 *= g[p];
                    dc0 *= g[p];
                }
                if let Some(a) = &self.ambient {
                    dc0 += a[p];
                }
            }
            // fixed-pattern delay: C exp(-i delta)
            let (re, im) = if self.fpn.is_some() { (re0 * rc + im0 * rs, im0 * rc - re0 * rs) } else { (re0, im0) };
            // |C| by sqrt rather than hypot: as exact (to 1 ulp) for any light
            // level a camera sees (no overflow below 1e150), and cheaper.
            let amp = (re * re + im * im).sqrt();
            let a = rt * m * g * amp;
            let b = rt * g * dc0;
            if !exact || cfg.write_taps {
                let cs = if amp > 0.0 {
                    let inv = 1.0 / amp;
                    (re * inv, -im * inv)
                } else {
                    (1.0, 0.0)
                };
                let t = tap_means(b, a, cs, &h);
                if single {
                    mu = t;
                } else {
                    mu[k] = t[k];
                }
            }
            last = (a, b, re, im);
        }
        let mut out = PixelOut::default();
        if exact {
            // Exact demodulation of noiseless sinusoidal taps.
            let (a, b, re, im) = last;
            let amp_counts = a / e;
            out.amplitude = amp_counts as f32;
            out.intensity = (b / e) as f32;
            out.range = if a > 0.0 { range_of_phase(phase_of(re, im), self.modulation_hz) as f32 } else { 0.0 };
            let (flags, c) = cfg.confidence.grade(amp_counts, false, 0.0);
            out.flags = flags;
            out.confidence = c;
            if cfg.write_taps {
                out.taps = mu.map(|t| (t / e) as f32);
            }
            return out;
        }
        let mut nk = mu;
        if cfg.noise.enabled {
            let mut rng = pixel_rng(seed, frame_index, p as u64);
            let read2 = cfg.noise.read_noise_e * cfg.noise.read_noise_e;
            if cfg.noise.shot && nk.iter().all(|&v| v >= POISSON_EXACT_BELOW) {
                // Shot and read noise are both normal here: one draw of
                // their summed variance per tap.
                let z = [normal(&mut rng), normal(&mut rng), normal(&mut rng), normal(&mut rng)];
                for (v, z) in nk.iter_mut().zip(z) {
                    *v += (*v + read2).sqrt() * z;
                }
            } else {
                for v in nk.iter_mut() {
                    let s = if cfg.noise.shot { shot(&mut rng, *v) } else { *v };
                    *v = if read2 > 0.0 { s + read2.sqrt() * normal(&mut rng) } else { s };
                }
            }
        }
        let mut saturated = false;
        if cfg.saturation.enabled {
            let fw = cfg.saturation.full_well_e;
            for v in nk.iter_mut() {
                if *v >= fw {
                    *v = fw;
                    saturated = true;
                }
            }
        }
        let mut counts = nk.map(|v| v / e);
        if cfg.quantization.enabled {
            let top = cfg.quantization.max_code();
            for c in counts.iter_mut() {
                // round half up of a non-negative value
                *c = (c.clamp(0.0, top) + 0.5).floor();
                if *c >= top {
                    saturated = true;
                }
            }
        }
        let d = demodulate(counts);
        out.amplitude = d.amplitude as f32;
        out.intensity = d.offset as f32;
        out.range = if d.amplitude > 0.0 { range_of_phase(d.phase, self.modulation_hz) as f32 } else { 0.0 };
        let sigma = if cfg.confidence.enabled && d.amplitude > 0.0 { self.predicted_sigma_m(d.amplitude * e, d.offset * e) } else { 0.0 };
        let (flags, c) = cfg.confidence.grade(d.amplitude, saturated, sigma);
        out.flags = flags;
        out.confidence = c;
        if cfg.write_taps {
            out.taps = counts.map(|t| t as f32);
        }
        out
    }
}

/// Sensors built by [`read_out`], most recent last.
static CACHE: Mutex<Vec<Arc<Sensor>>> = Mutex::new(Vec::new());
const CACHE_LEN: usize = 4;

fn cached(cfg: &SensorConfig, modulation_hz: f64, camera: &CameraModel) -> Arc<Sensor> {
    let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(s) = c.iter().find(|s| s.modulation_hz.to_bits() == modulation_hz.to_bits() && s.camera == *camera && s.cfg == *cfg) {
        return Arc::clone(s);
    }
    let s = Arc::new(Sensor::new(cfg, modulation_hz, camera));
    if c.len() >= CACHE_LEN {
        c.remove(0);
    }
    c.push(Arc::clone(&s));
    s
}

/// Reads out one frame: the light image of a static pose through the
/// configured sensor of `camera`. The same inputs, `seed` and
/// `frame_index` give the same bytes.
pub fn read_out(
    cfg: &SensorConfig,
    modulation_hz: f64,
    camera: &CameraModel,
    light: &LightImage,
    seed: u64,
    frame_index: u64,
) -> SensorOutput {
    cached(cfg, modulation_hz, camera).read_out(light, seed, frame_index)
}

/// Output slices of one block of [`exact_block`].
struct ExactOut<'a> {
    range: &'a mut [f32],
    amplitude: &'a mut [f32],
    intensity: &'a mut [f32],
    confidence: &'a mut [f32],
    flags: &'a mut [u8],
}

/// The light of pixels `base + k` (a lane beyond `count` repeats the last
/// pixel) through the per-pixel gains and the fixed pattern, as
/// [`Sensor::pixel`] computes it: the phasor `(re, im)` and the
/// correlation amplitude `a` and offset `b` in electrons.
#[inline(always)]
fn light4(s: &Sensor, l: &LightImage, base: usize, count: usize) -> (F4, F4, F4, F4) {
    let cfg = &s.cfg;
    let rt = cfg.radiometry.electrons_per_unit();
    let m = cfg.radiometry.demodulation_contrast;
    let idx = |k: usize| base + k.min(count - 1);
    let load = |v: &[f64]| match v.get(base..base + 4) {
        Some(x) if count == 4 => F4([x[0], x[1], x[2], x[3]]),
        _ => F4([v[idx(0)], v[idx(1)], v[idx(2)], v[idx(3)]]),
    };
    let (mut re0, mut im0, mut dc0) = (load(&l.re), load(&l.im), load(&l.dc));
    if s.psf.is_none() {
        if let Some(g) = &s.own_gain {
            let g = load(g);
            (re0, im0, dc0) = (re0 * g, im0 * g, dc0 * g);
        }
        if let Some(a) = &s.ambient {
            dc0 = dc0 + load(a);
        }
    }
    let (g, re, im) = match &s.fpn {
        Some((gain, rot)) => {
            let (rc, rs) = (F4(lanes(|k| rot[idx(k)].0)), F4(lanes(|k| rot[idx(k)].1)));
            (load(gain), re0 * rc + im0 * rs, im0 * rc - re0 * rs)
        }
        None => (F4::splat(1.0), re0, im0),
    };
    let amp = (re * re + im * im).sqrt();
    (re, im, rt * m * g * amp, rt * g * dc0)
}

/// Writes the first `count` lanes of four pixels' results at `j0`.
#[inline(always)]
fn write_block(
    out: &mut ExactOut,
    j0: usize,
    count: usize,
    amplitude: [f32; 4],
    intensity: [f32; 4],
    range: [f32; 4],
    graded: [(u8, f32); 4],
) {
    let chans = [
        (&mut *out.amplitude, amplitude),
        (&mut *out.intensity, intensity),
        (&mut *out.range, range),
        (&mut *out.confidence, lanes(|k| graded[k].1)),
    ];
    for (o, v) in chans {
        o[j0..j0 + count].copy_from_slice(&v[..count]);
    }
    out.flags[j0..j0 + count].copy_from_slice(&lanes(|k| graded[k].0)[..count]);
}

crate::simd_fn! {
    /// The exact demodulation of [`Sensor::pixel`] (one light, no tap
    /// defects, no taps written) for the pixels from `start`, four at a
    /// time in SIMD lanes with the same arithmetic: the same bits.
    fn exact_block(s: &Sensor, l: &LightImage, start: usize, out: &mut ExactOut) {
        let cfg = &s.cfg;
        let e = cfg.radiometry.electrons_per_count;
        let n = out.range.len();
        let mut j0 = 0;
        while j0 < n {
            let count = (n - j0).min(4);
            let (re, im, a, b) = light4(s, l, start + j0, count);
            let amp_counts = a / e;
            let intensity = b / e;
            let p = trig::atan2_4(-im, re);
            let phi = F4::select(p.lt(F4::splat(0.0)), p + TAU, p);
            let range = F4::select(a.gt(F4::splat(0.0)), crate::profile::C * phi / (2.0 * TAU * s.modulation_hz), F4::splat(0.0));
            let f32s = |v: F4| lanes(|k| v.0[k] as f32);
            let graded: [(u8, f32); 4] = lanes(|k| cfg.confidence.grade(amp_counts.0[k], false, 0.0));
            write_block(out, j0, count, f32s(amp_counts), f32s(intensity), f32s(range), graded);
            j0 += count;
        }
    }
}

crate::simd_fn! {
    /// [`Sensor::pixel`] with tap defects (one light, no taps written) for
    /// the pixels from `start`, four at a time in SIMD lanes with the same
    /// arithmetic; each pixel's random draws come from its own stream in
    /// the per-pixel order. The same bits.
    fn noisy_block(s: &Sensor, l: &LightImage, start: usize, seed: u64, frame_index: u64, out: &mut ExactOut) {
        let cfg = &s.cfg;
        let e = cfg.radiometry.electrons_per_count;
        let h = cfg.wiggling.weights();
        let read2 = cfg.noise.read_noise_e * cfg.noise.read_noise_e;
        let zero = F4::splat(0.0);
        let n = out.range.len();
        let mut j0 = 0;
        while j0 < n {
            let count = (n - j0).min(4);
            let base = start + j0;
            let (re, im, a, b) = light4(s, l, base, count);
            // Tap means (taps::tap_means in lanes).
            let amp = (re * re + im * im).sqrt();
            let pos = amp.gt(zero);
            let inv = 1.0 / amp;
            let (c1, s1) = (F4::select(pos, re * inv, F4::splat(1.0)), F4::select(pos, -im * inv, zero));
            let (mut ge, mut go) = (c1, s1);
            if h[0] != 0.0 || h[1] != 0.0 || h[2] != 0.0 {
                let (c2, s2) = (c1 * c1 - s1 * s1, 2.0 * c1 * s1);
                let (c3, s3) = (c1 * c2 - s1 * s2, s1 * c2 + c1 * s2);
                let (c5, s5) = (c3 * c2 - s3 * s2, s3 * c2 + c3 * s2);
                let (c7, s7) = (c5 * c2 - s5 * s2, s5 * c2 + c5 * s2);
                ge = ge + (h[0] * c3 + h[1] * c5 + h[2] * c7);
                go = go + (-h[0] * s3 + h[1] * s5 - h[2] * s7);
            }
            let mut nk = [(b + a * ge).max(zero), (b + a * go).max(zero), (b - a * ge).max(zero), (b - a * go).max(zero)];
            if cfg.noise.enabled {
                // Per pixel, as Sensor::pixel: one normal draw per tap of
                // their summed variance, or exact Poisson counts and then
                // read noise where a tap is dim.
                let mut z = [[0.0f64; 4]; 4];
                let mut normal_lane = [false; 4];
                for k in 0..count {
                    let mut rng = pixel_rng(seed, frame_index, (base + k) as u64);
                    if cfg.noise.shot && nk.iter().all(|t| t.0[k] >= POISSON_EXACT_BELOW) {
                        normal_lane[k] = true;
                        for zj in z.iter_mut() {
                            zj[k] = normal(&mut rng);
                        }
                    } else {
                        for t in nk.iter_mut() {
                            let v = t.0[k];
                            let sh = if cfg.noise.shot { shot(&mut rng, v) } else { v };
                            t.0[k] = if read2 > 0.0 { sh + read2.sqrt() * normal(&mut rng) } else { sh };
                        }
                    }
                }
                let m = M4(lanes(|k| if normal_lane[k.min(count - 1)] { u64::MAX } else { 0 }));
                for (t, zj) in nk.iter_mut().zip(&z) {
                    let zj = F4(lanes(|k| zj[k.min(count - 1)]));
                    *t = F4::select(m, *t + (*t + read2).sqrt() * zj, *t);
                }
            }
            let mut saturated = M4([0; 4]);
            if cfg.saturation.enabled {
                let fw = F4::splat(cfg.saturation.full_well_e);
                for t in nk.iter_mut() {
                    let full = t.ge(fw);
                    saturated = saturated | full;
                    *t = F4::select(full, fw, *t);
                }
            }
            let mut counts = nk.map(|t| t / e);
            if cfg.quantization.enabled {
                let top = cfg.quantization.max_code();
                for c in counts.iter_mut() {
                    // round half up of a non-negative value
                    *c = F4(lanes(|k| (c.0[k].clamp(0.0, top) + 0.5).floor()));
                    saturated = saturated | c.ge(F4::splat(top));
                }
            }
            // Demodulation (taps::demodulate in lanes).
            let (x, y) = (counts[0] - counts[2], counts[1] - counts[3]);
            let p = trig::atan2_4(y, x);
            let phase = F4::select(p.lt(zero), p + TAU, p);
            let amplitude = 0.5 * (x * x + y * y).sqrt();
            let offset = 0.25 * (counts[0] + counts[1] + counts[2] + counts[3]);
            let has = amplitude.gt(zero);
            let range = F4::select(has, crate::profile::C * phase / (2.0 * TAU * s.modulation_hz), zero);
            let sigma = if cfg.confidence.enabled { F4(lanes(|k| if has.0[k] != 0 { s.predicted_sigma_m(amplitude.0[k] * e, offset.0[k] * e) } else { 0.0 })) } else { zero };
            let graded: [(u8, f32); 4] = lanes(|k| cfg.confidence.grade(amplitude.0[k], saturated.0[k] != 0, sigma.0[k]));
            let f32s = |v: F4| lanes(|k| v.0[k] as f32);
            write_block(out, j0, count, f32s(amplitude), f32s(offset), f32s(range), graded);
            j0 += count;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Reads out `l` and checks every pixel's outputs, bit for bit, against
    /// [`Sensor::pixel`]; returns the intensities.
    fn same_bits_as_per_pixel(s: &Sensor, l: &LightImage, seed: u64, frame: u64, what: &str) -> Vec<f32> {
        let out = s.read_out(l, seed, frame);
        let staged = s.staged(l);
        for p in 0..out.range.len() {
            let px = s.pixel(&[staged.as_ref()], p, seed, frame);
            assert_eq!(
                (out.range[p].to_bits(), out.amplitude[p].to_bits(), out.intensity[p].to_bits(), out.confidence[p].to_bits(), out.flags[p]),
                (px.range.to_bits(), px.amplitude.to_bits(), px.intensity.to_bits(), px.confidence.to_bits(), px.flags),
                "{what} pixel {p}"
            );
        }
        out.intensity
    }

    /// The four-lane exact demodulation writes the bits of the per-pixel
    /// code, with every image-space gain and the fixed pattern on, with and
    /// without the PSF (which moves the gains before the pixel stage).
    #[test]
    fn exact_lanes_give_the_bits_of_the_per_pixel_code() {
        for psf in ["true", "false"] {
            let sets: Vec<String> = ["noise", "saturation", "quantization", "wiggling", "multipath"]
                .iter()
                .map(|d| format!("sensor.{d}.enabled=false"))
                .chain([format!("sensor.psf.enabled={psf}"), "sensor.ambient.enabled=true".into()])
                .collect();
            let profile = crate::profile::CameraProfile::load("sr3000", &sets).unwrap();
            assert!(profile.sensor.fpn.enabled && profile.sensor.vignetting.enabled && !profile.sensor.tap_defects());
            let camera = profile.camera();
            let s = Sensor::new(&profile.sensor, profile.modulation_hz, &camera);
            let mut l = LightImage::zeros(camera.width, camera.height);
            let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(5);
            for p in 0..camera.len() {
                if p % 13 != 0 {
                    l.re[p] = r.random_range(-1.0..1.0) * 1e-3;
                    l.im[p] = r.random_range(-1.0..1.0) * 1e-3;
                    l.dc[p] = l.re[p].hypot(l.im[p]) * 1.5;
                }
            }
            same_bits_as_per_pixel(&s, &l, 1, 0, &format!("psf {psf}"));
        }
    }

    /// The four-lane read-out with tap defects writes the bits of the
    /// per-pixel code: noise (normal and exact-Poisson taps), saturation,
    /// quantisation, wiggling, confidence, each on its own and together,
    /// with and without the PSF.
    #[test]
    fn noisy_lanes_give_the_bits_of_the_per_pixel_code() {
        let all = ["noise", "saturation", "quantization", "wiggling"];
        let mut cases: Vec<Vec<String>> =
            all.iter().map(|on| all.iter().map(|d| format!("sensor.{d}.enabled={}", d == on)).collect()).collect();
        cases.push(vec!["sensor.noise.shot=false".into()]);
        cases.push(vec!["sensor.noise.read_noise_e=0".into(), "sensor.confidence.enabled=false".into()]);
        cases.push(vec![]);
        let mut poisson = 0;
        for psf in ["true", "false"] {
            for case in &cases {
                let sets: Vec<String> =
                    case.iter().cloned().chain([format!("sensor.psf.enabled={psf}"), "sensor.ambient.enabled=true".into()]).collect();
                let profile = crate::profile::CameraProfile::load("sr3000", &sets).unwrap();
                assert!(profile.sensor.tap_defects(), "{sets:?}");
                let camera = profile.camera();
                let s = Sensor::new(&profile.sensor, profile.modulation_hz, &camera);
                let mut l = LightImage::zeros(camera.width, camera.height);
                let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(6);
                for p in 0..camera.len() {
                    if p % 13 != 0 {
                        // from a few electrons (Poisson taps) to past the full well
                        let a = 10f64.powf(r.random_range(-9.0..0.5));
                        let phi: f64 = r.random_range(0.0..TAU);
                        (l.re[p], l.im[p]) = (a * phi.cos(), -a * phi.sin());
                        l.dc[p] = a * r.random_range(1.0..2.0);
                    }
                }
                let intensity = same_bits_as_per_pixel(&s, &l, 9, 3, &format!("{sets:?}"));
                let e = profile.sensor.radiometry.electrons_per_count;
                poisson += intensity.iter().filter(|&&i| i > 0.0 && i as f64 * e < POISSON_EXACT_BELOW).count();
            }
        }
        assert!(poisson > 1000, "too few dim pixels to exercise the Poisson path: {poisson}");
    }
}
