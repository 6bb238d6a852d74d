//! The reader: a sidecar and the arrays it names, as [`Frame`]s with the
//! channels `range` (radial metres along the pixel's ray) and `amplitude`
//! (and, from taps, `intensity`), and as a [`FrameSource`] the navigator
//! runs on.
//!
//! Per pixel of frame `k` (row `r`, column `c` of the image as read, after
//! the flips; the file's pixel is row `H - 1 - r` with `flip_vertical`,
//! column `W - 1 - c` with `flip_horizontal`):
//!
//! - from a distance array: `d = value * unit - offset_m` (metres); with
//!   `kind = "radial"` the range is `d`, with `kind = "z"` it is
//!   `d * |ray| / ray.z = d * sqrt(1 + ((c - cx) / fx)^2 + ((r - cy) / fy)^2)`
//!   with the sidecar's camera. `amplitude = value * scale`.
//! - from taps: [`super::taps`]: the range of the demodulated phase less
//!   `offset_m`, wrapped to the ambiguity range, `amplitude = scale *
//!   hypot(A0 - A180, A270 - A90) / 2`, `intensity` the taps' mean. A pixel
//!   whose taps cancel (amplitude 0) has range 0, which the navigator
//!   treats as no return, as it does the simulator's.
//!
//! A value that is not finite stays NaN; a range of 0 or below is what
//! [`crate::filters::valid_range`] rejects, so a camera's "no return" zero
//! stays invalid after the offset. All arrays are read when the recording
//! is opened (a measured set is a few megabytes); frames are computed when
//! asked for.

use super::error::MeasuredError;
use super::npy::{Dtype, NpyArray, NpzArchive, fmt_shape, read_npy};
use super::sidecar::{DistanceKind, Inputs, Sidecar};
use super::taps::{demodulate, range_from_phase};
use crate::camera::{CameraModel, MAX_IMAGE_SIDE};
use crate::config::NavConfig;
use crate::error::{CoreError, Result as CoreResult};
use crate::frame::{Frame, channels};
use crate::nav::Navigator;
use crate::recording::{FrameInfo, FrameSource};
use crate::tomldoc::{FieldError, TomlDoc};
use std::path::{Path, PathBuf};

/// Frame interval given to the frames of a 3-D array, whose files carry
/// no time: frame `k` is at `k` seconds (as MESA frames,
/// [`crate::recording::MESA_FRAME_INTERVAL_S`]).
pub const MEASURED_FRAME_INTERVAL_S: f64 = 1.0;

/// Where one array of a recording was read from.
#[derive(Debug, Clone, PartialEq)]
pub struct ArraySource {
    /// The sidecar key that names it (`arrays.tap2`).
    pub key: String,
    /// The name the sidecar gives (`phase180_avg.npy`, or `dist` in an
    /// `.npz`).
    pub name: String,
    /// The file: the `.npy`, or the `.npz` that holds it.
    pub path: PathBuf,
    /// Its element type as stored.
    pub dtype: Dtype,
    /// Its shape as stored.
    pub shape: Vec<usize>,
}

/// The arrays' values, in file order.
#[derive(Debug, Clone)]
enum Data {
    Distance {
        distance: Vec<f64>,
        amplitude: Vec<f64>,
        metres_per_unit: f64,
    },
    /// Taps at 0, 90, 180 and 270 degrees.
    Taps {
        by_phase: [Vec<f64>; 4],
    },
}

/// A sidecar with its arrays (module docs).
#[derive(Debug, Clone)]
pub struct MeasuredRecording {
    sidecar_path: PathBuf,
    data_dir: PathBuf,
    sidecar: Sidecar,
    width: usize,
    height: usize,
    frames: usize,
    camera: Option<CameraModel>,
    sources: Vec<ArraySource>,
    data: Data,
    /// `1 / ray.z` of every pixel of the image as read, for z depth.
    z_to_range: Option<Vec<f64>>,
}

impl MeasuredRecording {
    /// Opens a sidecar and reads the arrays it names, from the sidecar's
    /// folder.
    pub fn open(sidecar: &Path) -> Result<MeasuredRecording, MeasuredError> {
        let dir = sidecar.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        MeasuredRecording::open_with_data(sidecar, dir)
    }

    /// Opens a sidecar and reads the arrays it names from `data_dir` (a
    /// sidecar kept apart from read-only data, as the examples in
    /// `core/measured/` are).
    pub fn open_with_data(sidecar: &Path, data_dir: &Path) -> Result<MeasuredRecording, MeasuredError> {
        let text = std::fs::read_to_string(sidecar).map_err(|e| MeasuredError::io(sidecar, e))?;
        let parsed = Sidecar::from_toml_str(&text, sidecar)?;
        MeasuredRecording::build(parsed, sidecar, data_dir, Some(&text))
    }

    /// A recording of a sidecar made in code (validated here; errors name
    /// `sidecar_path` without lines), its arrays read from `data_dir`.
    pub fn from_sidecar(sidecar: Sidecar, sidecar_path: &Path, data_dir: &Path) -> Result<MeasuredRecording, MeasuredError> {
        let err =
            |e: FieldError| MeasuredError::Sidecar { path: sidecar_path.to_path_buf(), line: None, field: e.field, message: e.message };
        sidecar.validate().map_err(err)?;
        MeasuredRecording::build(sidecar, sidecar_path, data_dir, None)
    }

    fn build(sidecar: Sidecar, sidecar_path: &Path, data_dir: &Path, text: Option<&str>) -> Result<MeasuredRecording, MeasuredError> {
        let doc = text.and_then(TomlDoc::parse);
        let field_err = |e: FieldError| MeasuredError::Sidecar {
            path: sidecar_path.to_path_buf(),
            line: doc.as_ref().and_then(|d| d.line_of(&e.field)),
            field: e.field,
            message: e.message,
        };
        let inputs = sidecar.inputs().map_err(field_err)?;
        let mut loader = Loader::new(&sidecar, data_dir)?;
        let mut sources = Vec::new();
        let mut dims: Option<(usize, usize, usize, String, Vec<usize>)> = None;
        let mut load = |key: &str, name: &str| -> Result<Vec<f64>, MeasuredError> {
            let (array, source) = loader.load(key, name)?;
            let d = frame_dims(&array, &source)?;
            match &dims {
                None => dims = Some((d.0, d.1, d.2, key.to_string(), array.shape.clone())),
                Some((_, _, _, first_key, first_shape)) if *first_shape != array.shape => {
                    return Err(MeasuredError::Shape {
                        path: source.path.clone(),
                        array: loader.npz_array_name(name),
                        message: format!(
                            "`{key}` is {}, but `{first_key}` is {}; every array must have the same shape",
                            fmt_shape(&array.shape),
                            fmt_shape(first_shape)
                        ),
                    });
                }
                Some(_) => {}
            }
            sources.push(source);
            Ok(array.data)
        };
        let data = match inputs {
            Inputs::Distance { distance, amplitude, unit, .. } => Data::Distance {
                distance: load("arrays.distance", distance)?,
                amplitude: load("arrays.amplitude", amplitude)?,
                metres_per_unit: unit.metres(),
            },
            Inputs::Taps { by_phase, keys } => Data::Taps {
                by_phase: [
                    load(keys[0], by_phase[0])?,
                    load(keys[1], by_phase[1])?,
                    load(keys[2], by_phase[2])?,
                    load(keys[3], by_phase[3])?,
                ],
            },
        };
        let Some((frames, height, width, _, _)) = dims else {
            return Err(field_err(FieldError::new("arrays", "names no array")));
        };
        let camera = sidecar.camera_model(width, height).map_err(field_err)?;
        let z_to_range = match (&inputs, &camera) {
            (Inputs::Distance { kind: DistanceKind::Z, .. }, Some(cam)) => {
                let mut f = Vec::with_capacity(width * height);
                for r in 0..height {
                    for c in 0..width {
                        f.push(1.0 / cam.ray(c as f64, r as f64).z);
                    }
                }
                Some(f)
            }
            (Inputs::Distance { kind: DistanceKind::Z, .. }, None) => {
                return Err(field_err(FieldError::new("distance.kind", "\"z\" needs a [camera] table to convert depth to range")));
            }
            _ => None,
        };
        Ok(MeasuredRecording {
            sidecar_path: sidecar_path.to_path_buf(),
            data_dir: data_dir.to_path_buf(),
            sidecar,
            width,
            height,
            frames,
            camera,
            sources,
            data,
            z_to_range,
        })
    }

    /// The sidecar.
    pub fn sidecar(&self) -> &Sidecar {
        &self.sidecar
    }

    /// The sidecar's file.
    pub fn sidecar_path(&self) -> &Path {
        &self.sidecar_path
    }

    /// The folder the arrays were read from.
    pub fn data_dir(&self) -> &Path {
        &self.data_dir
    }

    /// Where each array was read from, in the order read.
    pub fn sources(&self) -> &[ArraySource] {
        &self.sources
    }

    /// Image width (columns), pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height (rows), pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of frames: 1 for 2-D arrays, the first dimension of 3-D ones.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// Never true: an array with no frames is refused when opening.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// The camera of the sidecar's `[camera]` table, if it has one.
    pub fn camera(&self) -> Option<&CameraModel> {
        self.camera.as_ref()
    }

    /// True where the range is computed from taps.
    pub fn from_taps(&self) -> bool {
        matches!(self.data, Data::Taps { .. })
    }

    /// Frame `index` (module docs for the channels).
    pub fn frame(&self, index: usize) -> Result<Frame, MeasuredError> {
        if index >= self.frames {
            return Err(MeasuredError::FrameIndex { path: self.sidecar_path.clone(), index, frames: self.frames });
        }
        let (w, h) = (self.width, self.height);
        let n = w * h;
        let base = index * n;
        let (fv, fh) = (self.sidecar.flip_vertical, self.sidecar.flip_horizontal);
        let src = |p: usize| {
            let (r, c) = (p / w, p % w);
            base + (if fv { h - 1 - r } else { r }) * w + if fh { w - 1 - c } else { c }
        };
        let offset = self.sidecar.distance.offset_m;
        let scale = self.sidecar.amplitude.scale;
        let mut frame = Frame::new(w, h);
        let insert_err = |e: CoreError| MeasuredError::Shape { path: self.sidecar_path.clone(), array: None, message: e.to_string() };
        match &self.data {
            Data::Distance { distance, amplitude, metres_per_unit } => {
                let range: Vec<f32> = (0..n)
                    .map(|p| {
                        let d = distance[src(p)] * metres_per_unit - offset;
                        (match &self.z_to_range {
                            Some(f) => d * f[p],
                            None => d,
                        }) as f32
                    })
                    .collect();
                let amp: Vec<f32> = (0..n).map(|p| (amplitude[src(p)] * scale) as f32).collect();
                frame.insert(channels::RANGE, range).map_err(insert_err)?;
                frame.insert(channels::AMPLITUDE, amp).map_err(insert_err)?;
            }
            Data::Taps { by_phase: [a0, a90, a180, a270] } => {
                let f = self.sidecar.modulation_hz;
                let (mut range, mut amp, mut intensity) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
                for p in 0..n {
                    let s = src(p);
                    let d = demodulate(a0[s], a90[s], a180[s], a270[s]);
                    range.push(if d.amplitude == 0.0 { 0.0 } else { range_from_phase(d.phase_rad, f, offset) as f32 });
                    amp.push((d.amplitude * scale) as f32);
                    intensity.push(d.intensity as f32);
                }
                frame.insert(channels::RANGE, range).map_err(insert_err)?;
                frame.insert(channels::AMPLITUDE, amp).map_err(insert_err)?;
                frame.insert(channels::INTENSITY, intensity).map_err(insert_err)?;
            }
        }
        Ok(frame)
    }

    /// Every frame.
    pub fn frames(&self) -> Result<Vec<Frame>, MeasuredError> {
        (0..self.frames).map(|i| self.frame(i)).collect()
    }

    /// One line on what was opened, e.g. `measured Melexis MLX75027, 1
    /// frame of 640 x 385 from four taps at 60 MHz (phase0_avg.npy, ...)`.
    pub fn describe(&self) -> String {
        let what = if self.from_taps() { "four taps" } else { "distance and amplitude" };
        let names: Vec<&str> = self.sources.iter().map(|s| s.name.as_str()).collect();
        format!(
            "measured {}, {} frame{} of {} x {} from {what} at {} MHz ({})",
            self.sidecar.sensor,
            self.frames,
            if self.frames == 1 { "" } else { "s" },
            self.width,
            self.height,
            self.sidecar.modulation_hz / 1e6,
            names.join(", ")
        )
    }
}

/// `(frames, rows, cols)` of an array: 2-D is one frame.
fn frame_dims(a: &NpyArray, source: &ArraySource) -> Result<(usize, usize, usize), MeasuredError> {
    let shape_err = |message: String| MeasuredError::Shape {
        path: source.path.clone(),
        array: (source.path.extension().is_some_and(|e| e.eq_ignore_ascii_case("npz"))).then(|| source.name.clone()),
        message,
    };
    let (f, r, c) = match a.shape[..] {
        [r, c] => (1, r, c),
        [f, r, c] => (f, r, c),
        _ => {
            return Err(shape_err(format!(
                "`{}` is {} ({}-D); expected rows x cols, or frames x rows x cols",
                source.key,
                fmt_shape(&a.shape),
                a.shape.len()
            )));
        }
    };
    if f == 0 || r == 0 || c == 0 {
        return Err(shape_err(format!("`{}` is {}: no pixels", source.key, fmt_shape(&a.shape))));
    }
    if r > MAX_IMAGE_SIDE || c > MAX_IMAGE_SIDE {
        return Err(shape_err(format!(
            "`{}` is {}: an image side of at most {MAX_IMAGE_SIDE} pixels is read",
            source.key,
            fmt_shape(&a.shape)
        )));
    }
    Ok((f, r, c))
}

/// Reads the arrays a sidecar names: from its `.npz`, or as `.npy` files.
struct Loader {
    dir: PathBuf,
    npz: Option<NpzArchive>,
}

impl Loader {
    fn new(sidecar: &Sidecar, dir: &Path) -> Result<Loader, MeasuredError> {
        let npz = match &sidecar.arrays.npz {
            Some(name) => Some(NpzArchive::open(&dir.join(name))?),
            None => None,
        };
        Ok(Loader { dir: dir.to_path_buf(), npz })
    }

    /// The array name errors give for an entry of the `.npz` (a `.npy` file
    /// is named by its path alone).
    fn npz_array_name(&self, name: &str) -> Option<String> {
        self.npz.as_ref().map(|_| name.to_string())
    }

    fn load(&mut self, key: &str, name: &str) -> Result<(NpyArray, ArraySource), MeasuredError> {
        let (array, path) = match &mut self.npz {
            Some(z) => (z.array(name)?, z.path().to_path_buf()),
            None => {
                let path = self.dir.join(name);
                if !path.is_file() {
                    let folder = path.parent().unwrap_or(&self.dir);
                    return Err(MeasuredError::MissingArray { path: path.clone(), array: name.to_string(), available: npy_files(folder) });
                }
                (read_npy(&path)?, path)
            }
        };
        let source = ArraySource { key: key.to_string(), name: name.to_string(), path, dtype: array.dtype, shape: array.shape.clone() };
        Ok((array, source))
    }
}

/// The `.npy` files of `dir`, sorted (none if it cannot be read).
fn npy_files(dir: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.to_ascii_lowercase().ends_with(".npy"))
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

impl FrameSource for MeasuredRecording {
    fn len(&self) -> usize {
        self.frames
    }

    /// Frame `i` of the sidecar, `i` seconds in ([`MEASURED_FRAME_INTERVAL_S`]).
    fn frame_info(&self, i: usize) -> Option<FrameInfo> {
        (i < self.frames).then(|| FrameInfo { index: i, time_s: i as f64 * MEASURED_FRAME_INTERVAL_S, path: self.sidecar_path.clone() })
    }

    fn read_frame(&self, i: usize) -> CoreResult<Frame> {
        Ok(self.frame(i)?)
    }

    /// A navigator for the sidecar's camera; an error naming the sidecar
    /// where it has no `[camera]` table.
    fn navigator(&self, cfg: NavConfig) -> CoreResult<Navigator> {
        let Some(cam) = &self.camera else {
            return Err(MeasuredError::Sidecar {
                path: self.sidecar_path.clone(),
                line: None,
                field: "camera".into(),
                message: "missing; the navigator needs the camera's intrinsics (fx, fy, cx, cy) or horizontal_fov_deg".into(),
            }
            .into());
        };
        Navigator::new(cam, cfg).map_err(|e| e.in_file(&self.sidecar_path))
    }

    /// Raw-count gates ([`NavConfig::counts`]): measured amplitudes are the
    /// camera's own units.
    fn default_config(&self) -> NavConfig {
        NavConfig::counts()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measured::npy::tests::{f64_npy, npy_bytes, npz_bytes};
    use std::f64::consts::TAU;

    const HEAD: &str = "format = \"tofpipe-measured\"\nversion = 1\nsensor = \"test\"\nmodulation_hz = 30e6\n";

    fn write(dir: &Path, name: &str, bytes: &[u8]) {
        std::fs::write(dir.join(name), bytes).unwrap();
    }

    fn u16_npy(shape: &[usize], v: &[u16]) -> Vec<u8> {
        npy_bytes("<u2", shape, false, &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
    }

    fn open(dir: &Path, sidecar: &str) -> Result<MeasuredRecording, MeasuredError> {
        write(dir, "recording.toml", sidecar.as_bytes());
        MeasuredRecording::open(&dir.join("recording.toml"))
    }

    #[test]
    fn distance_in_mm_flipped_less_the_offset_and_scaled_amplitude() {
        let dir = tempfile::tempdir().unwrap();
        // 2 rows x 3 columns, stored upside down and mirrored.
        write(dir.path(), "d.npy", &u16_npy(&[2, 3], &[1000, 1100, 1200, 2000, 2100, 0]));
        write(dir.path(), "a.npy", &npy_bytes("<f4", &[2, 3], false, &[1f32, 2., 3., 4., 5., 6.].map(f32::to_le_bytes).concat()));
        let rec = open(
            dir.path(),
            &format!(
                "{HEAD}flip_vertical = true\nflip_horizontal = true\n[arrays]\ndistance = \"d.npy\"\namplitude = \"a.npy\"\n\
                 [distance]\nunit = \"mm\"\nkind = \"radial\"\noffset_m = 0.5\n[amplitude]\nscale = 10\n"
            ),
        )
        .unwrap();
        assert_eq!((rec.width(), rec.height(), rec.len()), (3, 2, 1));
        let f = rec.frame(0).unwrap();
        let range = f.channel("range").unwrap();
        // Row 0 of the frame is the file's row 1, reversed.
        let want = [-0.5, 1.6, 1.5, 0.7, 0.6, 0.5];
        for (g, w) in range.iter().zip(want) {
            assert!((*g as f64 - w).abs() < 1e-6, "{range:?}");
        }
        assert_eq!(f.channel("amplitude").unwrap(), [60.0, 50.0, 40.0, 30.0, 20.0, 10.0]);
        assert!(f.get("intensity").is_none());
        // The "no return" zero stays invalid after the offset.
        assert!(!crate::filters::valid_range(range[0]));
        assert_eq!(rec.sources()[0].dtype, Dtype::U16);
        assert_eq!(rec.sources()[1].dtype, Dtype::F32);
    }

    #[test]
    fn z_depth_becomes_range_along_the_ray() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "z.npy", &f64_npy(&[2, 3], &[2.0; 6]));
        write(dir.path(), "a.npy", &f64_npy(&[2, 3], &[1.0; 6]));
        let rec = open(
            dir.path(),
            &format!(
                "{HEAD}[arrays]\ndistance = \"z.npy\"\namplitude = \"a.npy\"\n[distance]\nunit = \"m\"\nkind = \"z\"\n\
                 [camera]\nfx = 2.0\nfy = 4.0\ncx = 1.0\ncy = 0.5\n"
            ),
        )
        .unwrap();
        let f = rec.frame(0).unwrap();
        // Pixel (column 2, row 0): x = (2 - 1) / 2 = 0.5, y = (0 - 0.5) / 4
        // = -0.125, range = 2 * sqrt(1 + 0.25 + 0.015625) = 2.2500.
        let want = 2.0 * (1.0f64 + 0.25 + 0.015625).sqrt();
        assert!((f.at("range", 2, 0).unwrap() as f64 - want).abs() < 1e-6, "{:?}", f.at("range", 2, 0));
        // On the optical axis's column at the principal row's neighbours.
        let want = 2.0 * (1.0f64 + 0.015625).sqrt();
        assert!((f.at("range", 1, 1).unwrap() as f64 - want).abs() < 1e-6);
        assert_eq!(rec.camera().map(|c| c.fy), Some(4.0));
    }

    #[test]
    fn taps_give_the_analytic_range_per_frame_in_any_stored_order() {
        let dir = tempfile::tempdir().unwrap();
        let (f_mod, offset) = (30e6, 0.3);
        let amb = 299_792_458.0 / (2.0 * f_mod);
        // Two frames of 1 x 4 pixels; phases across the wrap.
        let phases = [[0.1, 1.5, 3.0, 6.2], [0.0, 2.0, 4.0, 5.0]];
        let (amp, b) = (80.0, 300.0);
        let tap = |phase: f64, theta_deg: f64| -> f64 {
            // A0 - A180 = 2 amp sin(phase), A270 - A90 = 2 amp cos(phase).
            match theta_deg as u32 {
                0 => b + amp * phase.sin(),
                90 => b - amp * phase.cos(),
                180 => b - amp * phase.sin(),
                _ => b + amp * phase.cos(),
            }
        };
        // Stored as tap0 = 180, tap1 = 270, tap2 = 0, tap3 = 90 degrees.
        let order = [180.0, 270.0, 0.0, 90.0];
        for (k, theta) in order.iter().enumerate() {
            let v: Vec<f64> = phases.iter().flat_map(|row| row.iter().map(|&p| tap(p, *theta))).collect();
            write(dir.path(), &format!("t{k}.npy"), &f64_npy(&[2, 1, 4], &v));
        }
        let rec = open(
            dir.path(),
            &format!(
                "{HEAD}[arrays]\ntap0 = \"t0.npy\"\ntap1 = \"t1.npy\"\ntap2 = \"t2.npy\"\ntap3 = \"t3.npy\"\n\
                 tap_phase_deg = [180, 270, 0, 90]\n[distance]\noffset_m = {offset}\n"
            ),
        )
        .unwrap();
        assert_eq!((rec.len(), rec.width(), rec.height()), (2, 4, 1));
        assert!(rec.from_taps());
        for (k, row) in phases.iter().enumerate() {
            let f = rec.frame(k).unwrap();
            for (c, &p) in row.iter().enumerate() {
                let want = (299_792_458.0 / (4.0 * std::f64::consts::PI * f_mod) * p - offset).rem_euclid(amb);
                let got = f.at("range", c, 0).unwrap() as f64;
                assert!((got - want).abs() < 1e-5, "frame {k} px {c}: {got} vs {want}");
                assert!((f.at("amplitude", c, 0).unwrap() as f64 - amp).abs() < 1e-3);
                assert!((f.at("intensity", c, 0).unwrap() as f64 - b).abs() < 1e-3);
            }
        }
        assert!(phases.iter().flatten().all(|p| (0.0..TAU).contains(p)));
        let e = rec.frame(2).unwrap_err().to_string();
        assert!(e.ends_with("recording.toml: frame 2 out of range (the recording holds 2)"), "{e}");
        assert_eq!(FrameSource::len(&rec), 2);
        assert_eq!(rec.frame_info(1).map(|i| i.time_s), Some(1.0));
    }

    #[test]
    fn taps_that_cancel_give_range_zero() {
        let dir = tempfile::tempdir().unwrap();
        for k in 0..4 {
            write(dir.path(), &format!("t{k}.npy"), &f64_npy(&[1, 2], &[5.0, if k == 0 { 9.0 } else { 5.0 }]));
        }
        let rec =
            open(dir.path(), &format!("{HEAD}[arrays]\ntap0 = \"t0.npy\"\ntap1 = \"t1.npy\"\ntap2 = \"t2.npy\"\ntap3 = \"t3.npy\"\n"))
                .unwrap();
        let f = rec.frame(0).unwrap();
        assert_eq!(f.at("range", 0, 0), Some(0.0));
        assert_eq!(f.at("amplitude", 0, 0), Some(0.0));
        // A0 - A180 = 4, A270 - A90 = 0: a quarter turn, c / (8 f).
        let want = 299_792_458.0 / (8.0 * 30e6);
        assert!((f.at("range", 1, 0).unwrap() as f64 - want).abs() < 1e-6);
    }

    #[test]
    fn npz_arrays_and_their_errors() {
        let dir = tempfile::tempdir().unwrap();
        let npz = npz_bytes(&[("dist.npy", u16_npy(&[1, 2], &[1000, 2000])), ("amp.npy", u16_npy(&[1, 2], &[7, 8]))], true);
        write(dir.path(), "d.npz", &npz);
        let body = "[arrays]\nnpz = \"d.npz\"\ndistance = \"dist\"\namplitude = \"amp\"\n[distance]\nunit = \"mm\"\nkind = \"radial\"\n";
        let rec = open(dir.path(), &format!("{HEAD}{body}")).unwrap();
        assert_eq!(rec.frame(0).unwrap().channel("range").unwrap(), [1.0, 2.0]);
        assert_eq!(rec.sources()[0].path, dir.path().join("d.npz"));
        let e = open(dir.path(), &format!("{HEAD}{}", body.replace("\"amp\"", "\"amplitude\""))).unwrap_err();
        assert_eq!(e.to_string(), format!("{}: no array `amplitude` (the archive holds: dist, amp)", dir.path().join("d.npz").display()));
        // Shapes that differ.
        let npz = npz_bytes(&[("dist.npy", u16_npy(&[1, 2], &[1000, 2000])), ("amp.npy", u16_npy(&[2, 1], &[7, 8]))], false);
        write(dir.path(), "d.npz", &npz);
        let e = open(dir.path(), &format!("{HEAD}{body}")).unwrap_err();
        assert!(matches!(e, MeasuredError::Shape { .. }), "{e:?}");
        assert!(
            e.to_string().ends_with(
                "d.npz: array `amp`: `arrays.amplitude` is 2 x 1, but `arrays.distance` is 1 x 2; every array must have the same shape"
            ),
            "{e}"
        );
        // Cut in half: an error naming the file.
        write(dir.path(), "d.npz", &npz[..npz.len() / 2]);
        let e = open(dir.path(), &format!("{HEAD}{body}")).unwrap_err();
        assert!(matches!(e, MeasuredError::Npz { .. }), "{e:?}");
        assert!(e.to_string().starts_with(&dir.path().join("d.npz").display().to_string()), "{e}");
    }

    #[test]
    fn missing_files_and_bad_shapes_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "d.npy", &f64_npy(&[2, 2], &[1.0; 4]));
        write(dir.path(), "a.npy", &f64_npy(&[4], &[1.0; 4]));
        let body = "[arrays]\ndistance = \"d.npy\"\namplitude = \"amp.npy\"\n[distance]\nunit = \"m\"\nkind = \"radial\"\n";
        let e = open(dir.path(), &format!("{HEAD}{body}")).unwrap_err().to_string();
        assert!(e.ends_with("amp.npy: no such file (array `amp.npy`; the folder's .npy files: a.npy, d.npy)"), "{e}");
        write(dir.path(), "d.npy", &f64_npy(&[4], &[1.0; 4]));
        let e = open(dir.path(), &format!("{HEAD}{}", body.replace("amp.npy", "a.npy"))).unwrap_err().to_string();
        assert!(e.ends_with("d.npy: `arrays.distance` is (4,) (1-D); expected rows x cols, or frames x rows x cols"), "{e}");
        write(dir.path(), "d.npy", &f64_npy(&[0, 4], &[]));
        let e = open(dir.path(), &format!("{HEAD}{}", body.replace("amp.npy", "a.npy"))).unwrap_err().to_string();
        assert!(e.ends_with("d.npy: `arrays.distance` is 0 x 4: no pixels"), "{e}");
        // A camera that does not fit the arrays' image names its line.
        write(dir.path(), "d.npy", &f64_npy(&[2, 2], &[1.0; 4]));
        write(dir.path(), "a.npy", &f64_npy(&[2, 2], &[1.0; 4]));
        let text = format!("{HEAD}{}[camera]\nfx = 1.0\nfy = 1.0\ncx = 50.0\ncy = 0.5\n", body.replace("amp.npy", "a.npy"));
        let e = open(dir.path(), &text).unwrap_err();
        assert_eq!(e.line(), Some(14), "{e}");
        assert!(e.to_string().contains("camera.cx: 50 is out of range"), "{e}");
    }

    #[test]
    fn a_sidecar_made_in_code_is_validated_and_needs_a_camera_to_navigate() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "d.npy", &f64_npy(&[2, 2], &[1.0; 4]));
        write(dir.path(), "a.npy", &f64_npy(&[2, 2], &[1.0; 4]));
        let text = format!("{HEAD}[arrays]\ndistance = \"d.npy\"\namplitude = \"a.npy\"\n[distance]\nunit = \"m\"\nkind = \"radial\"\n");
        let mut s = Sidecar::from_toml_str(&text, Path::new("made.toml")).unwrap();
        let rec = MeasuredRecording::from_sidecar(s.clone(), Path::new("made.toml"), dir.path()).unwrap();
        let e = rec.navigator(NavConfig::counts()).map(|_| ()).unwrap_err();
        assert!(matches!(e, CoreError::Measured(MeasuredError::Sidecar { .. })));
        assert_eq!(e.path(), Some(Path::new("made.toml")));
        assert!(e.to_string().starts_with("made.toml: camera: missing; the navigator needs"), "{e}");
        assert!(rec.describe().starts_with("measured test, 1 frame of 2 x 2 from distance and amplitude at 30 MHz (d.npy, a.npy)"));
        s.modulation_hz = 0.0;
        let e = MeasuredRecording::from_sidecar(s, Path::new("made.toml"), dir.path()).unwrap_err().to_string();
        assert_eq!(e, "made.toml: modulation_hz: 0 is out of range; valid: (0, 1e10] Hz");
    }
}
