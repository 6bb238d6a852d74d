//! Measured data as NumPy arrays with a sidecar TOML
//! (`tofpipe_core::measured`, docs/measured-format.md): small `.npy` and
//! `.npz` files written here from known values and read back, and the two
//! MLX75027 sets in `../shared/measured/mlx75027-tabletop/` (never copied
//! into the repository) read through the sidecars shipped in
//! `core/measured/`. Without the measured folder those tests skip
//! (`tofpipe_core::testdata`), or fail with `TOFPIPE_REQUIRE_MEASURED=1`.

use std::f64::consts::PI;
use std::io::Write;
use std::path::{Path, PathBuf};
use tofpipe_core::CoreError;
use tofpipe_core::frame::Frame;
use tofpipe_core::measured::{MeasuredError, MeasuredRecording, Sidecar};
use tofpipe_core::recording::FrameSource;
use tofpipe_core::testdata::measured_dir;

const C: f64 = 299_792_458.0;

/// The sidecars shipped for the measured sets.
fn shipped(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/measured")).join(rel)
}

/// A version 1.0 `.npy` of `descr` (`<u2`) and raw little- or big-endian
/// data bytes, C order.
fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|n| n.to_string()).collect();
    let shape_txt = if shape.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((dict.len() as u16).to_le_bytes());
    out.extend(dict.as_bytes());
    out.extend(data);
    out
}

fn npy_f64(shape: &[usize], v: &[f64]) -> Vec<u8> {
    npy("<f8", shape, &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

fn npy_u16(shape: &[usize], v: &[u16]) -> Vec<u8> {
    npy("<u2", shape, &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

fn npz(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in entries {
        w.start_file(*name, opts).unwrap();
        w.write_all(bytes).unwrap();
    }
    w.finish().unwrap().into_inner()
}

const HEAD: &str = "format = \"tofpipe-measured\"\nversion = 1\nsensor = \"test camera\"\nmodulation_hz = 60e6\n";

fn sidecar(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("recording.toml");
    std::fs::write(&p, format!("{HEAD}{body}")).unwrap();
    p
}

#[test]
fn uint16_npz_distance_and_amplitude_read_back_per_frame() {
    let dir = tempfile::tempdir().unwrap();
    // 2 frames x 2 rows x 3 columns of distance (mm) and amplitude.
    let dist: Vec<u16> = (0..12).map(|i| 1000 + 100 * i).collect();
    let amp: Vec<u16> = (0..12).map(|i| 10 * i).collect();
    std::fs::write(dir.path().join("d.npz"), npz(&[("dist.npy", npy_u16(&[2, 2, 3], &dist)), ("amp.npy", npy_u16(&[2, 2, 3], &amp))]))
        .unwrap();
    let p = sidecar(
        dir.path(),
        "[arrays]\nnpz = \"d.npz\"\ndistance = \"dist\"\namplitude = \"amp\"\n[distance]\nunit = \"mm\"\nkind = \"radial\"\noffset_m = 0.6245\n",
    );
    let rec = MeasuredRecording::open(&p).unwrap();
    assert_eq!((rec.len(), rec.width(), rec.height()), (2, 3, 2));
    for k in 0..2 {
        let f = rec.read_frame(k).unwrap();
        for i in 0..6 {
            let want = (1000.0 + 100.0 * (6 * k + i) as f64) / 1000.0 - 0.6245;
            let got = f.channel("range").unwrap()[i] as f64;
            assert!((got - want).abs() < 1e-6, "frame {k} px {i}: {got} vs {want}");
            assert_eq!(f.channel("amplitude").unwrap()[i], (10 * (6 * k + i)) as f32);
        }
    }
}

#[test]
fn float32_taps_give_the_analytic_distance() {
    let dir = tempfile::tempdir().unwrap();
    let f_mod = 60e6;
    let (w, h) = (16, 8);
    // A phase ramp over the whole turn, amplitude and offset per pixel.
    let n = w * h;
    let phase: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * 2.0 * PI / n as f64).collect();
    let amp: Vec<f64> = (0..n).map(|i| 50.0 + i as f64).collect();
    let dc = 400.0;
    // A0 - A180 = 2 a sin(phase), A270 - A90 = 2 a cos(phase).
    let taps: [Vec<f32>; 4] = [
        (0..n).map(|i| (dc + amp[i] * phase[i].sin()) as f32).collect(),
        (0..n).map(|i| (dc - amp[i] * phase[i].cos()) as f32).collect(),
        (0..n).map(|i| (dc - amp[i] * phase[i].sin()) as f32).collect(),
        (0..n).map(|i| (dc + amp[i] * phase[i].cos()) as f32).collect(),
    ];
    for (k, t) in taps.iter().enumerate() {
        let bytes: Vec<u8> = t.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(dir.path().join(format!("p{k}.npy")), npy("<f4", &[h, w], &bytes)).unwrap();
    }
    let offset = 0.1;
    let p = sidecar(
        dir.path(),
        &format!("[arrays]\ntap0 = \"p0.npy\"\ntap1 = \"p1.npy\"\ntap2 = \"p2.npy\"\ntap3 = \"p3.npy\"\n[distance]\noffset_m = {offset}\n"),
    );
    let f = MeasuredRecording::open(&p).unwrap().frame(0).unwrap();
    let amb = C / (2.0 * f_mod);
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let want = (C / (4.0 * PI * f_mod) * phase[i] - offset).rem_euclid(amb);
        let got = f.channel("range").unwrap()[i] as f64;
        // f32 taps: the phase to ~1e-6 rad, 0.4 um of range.
        let d = (got - want + amb / 2.0).rem_euclid(amb) - amb / 2.0;
        worst = worst.max(d.abs());
        assert!((f.channel("amplitude").unwrap()[i] as f64 - amp[i]).abs() < 1e-3);
    }
    assert!(worst < 1e-5, "{worst}");
}

#[test]
fn z_depth_is_converted_to_radial_range_with_the_intrinsics() {
    let dir = tempfile::tempdir().unwrap();
    // 4 columns x 3 rows, z = 1.5 m everywhere, int32 in mm.
    let z: Vec<u8> = (0..12).flat_map(|_| 1500i32.to_le_bytes()).collect();
    std::fs::write(dir.path().join("z.npy"), npy("<i4", &[3, 4], &z)).unwrap();
    std::fs::write(dir.path().join("a.npy"), npy_f64(&[3, 4], &[1.0; 12])).unwrap();
    let p = sidecar(
        dir.path(),
        "[arrays]\ndistance = \"z.npy\"\namplitude = \"a.npy\"\n[distance]\nunit = \"mm\"\nkind = \"z\"\n\
         [camera]\nfx = 3.0\nfy = 3.0\ncx = 1.5\ncy = 1.0\n",
    );
    let f = MeasuredRecording::open(&p).unwrap().frame(0).unwrap();
    // By hand: pixel (column 3, row 2): x = (3 - 1.5) / 3 = 0.5, y = (2 - 1)
    // / 3 = 1/3; |(x, y, 1)| = sqrt(1 + 1/4 + 1/9) = sqrt(49/36) = 7/6, so
    // range = 1.5 * 7 / 6 = 1.75 m.
    assert!((f.at("range", 3, 2).unwrap() - 1.75).abs() < 1e-6, "{:?}", f.at("range", 3, 2));
    // Pixel (0, 1): x = -0.5, y = 0: 1.5 * sqrt(1.25) = 1.677051 m.
    assert!((f.at("range", 0, 1).unwrap() as f64 - 1.5 * 1.25f64.sqrt()).abs() < 1e-6);
}

#[test]
fn truncated_npy_and_npz_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = npy_f64(&[8, 8], &[1.0; 64]);
    let a = npy_f64(&[8, 8], &[2.0; 64]);
    std::fs::write(dir.path().join("d.npy"), &d[..d.len() / 2]).unwrap();
    std::fs::write(dir.path().join("a.npy"), &a).unwrap();
    let body = "[arrays]\ndistance = \"d.npy\"\namplitude = \"a.npy\"\n[distance]\nunit = \"m\"\nkind = \"radial\"\n";
    let p = sidecar(dir.path(), body);
    let e = MeasuredRecording::open(&p).unwrap_err();
    assert!(matches!(e, MeasuredError::Truncated { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!(
            "{}: truncated: the header describes 8 x 8 float64 (512 bytes of data)",
            dir.path().join("d.npy").display()
        )),
        "{msg}"
    );
    // Through CoreError, the file is still named.
    let core: CoreError = e.into();
    assert_eq!(core.path(), Some(dir.path().join("d.npy").as_path()));
    // The npz cut in half.
    let z = npz(&[("dist.npy", d.clone()), ("amp.npy", a.clone())]);
    std::fs::write(dir.path().join("d.npz"), &z[..z.len() / 2]).unwrap();
    let p = sidecar(dir.path(), &format!("[arrays]\nnpz = \"d.npz\"\n{}", &body[9..].replace("d.npy", "dist").replace("a.npy", "amp")));
    let e = MeasuredRecording::open(&p).unwrap_err();
    assert!(matches!(e, MeasuredError::Npz { .. }), "{e:?}");
    assert!(e.to_string().starts_with(&format!("{}: not a readable .npz archive", dir.path().join("d.npz").display())), "{e}");
    // A wrong dtype and a missing array.
    std::fs::write(dir.path().join("d.npz"), npz(&[("dist.npy", npy("<c16", &[8, 8], &[0; 1024])), ("amp.npy", a)])).unwrap();
    let e = MeasuredRecording::open(&p).unwrap_err().to_string();
    assert!(e.ends_with("d.npz: array `dist`: dtype `<c16` is not read; valid: uint8, uint16, uint32, uint64, int8, int16, int32, int64, float32, float64 (either byte order)"), "{e}");
    std::fs::write(dir.path().join("d.npz"), npz(&[("dist.npy", d)])).unwrap();
    let e = MeasuredRecording::open(&p).unwrap_err().to_string();
    assert!(e.ends_with("d.npz: no array `amp` (the archive holds: dist)"), "{e}");
}

#[test]
fn unknown_sidecar_keys_give_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = sidecar(dir.path(), "[arrays]\ndistance = \"d.npy\"\namplitude = \"a.npy\"\n[distance]\nunits = \"mm\"\nkind = \"radial\"\n");
    let e = MeasuredRecording::open(&p).unwrap_err();
    assert_eq!(e.line(), Some(9));
    assert!(
        e.to_string()
            .starts_with(&format!("{}:9: distance.units: unknown field `units`, expected one of `unit`, `kind`, `offset_m`", p.display())),
        "{e}"
    );
}

#[test]
fn shipped_sidecars_are_valid() {
    for rel in [
        "mlx75027-tabletop/emulation/recording.toml",
        "mlx75027-tabletop/letters/recording.toml",
        "mlx75027-tabletop/letters/dist_amp.toml",
    ] {
        let s = Sidecar::load(&shipped(rel)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.modulation_hz, 60e6, "{rel}");
    }
}

/// The range difference `a - b` wrapped into `[-amb/2, amb/2)`.
fn wrapped(a: f64, b: f64, amb: f64) -> f64 {
    (a - b + amb / 2.0).rem_euclid(amb) - amb / 2.0
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Mean of the finite, positive ranges of rows `rows` of a frame.
fn rows_mean(f: &Frame, rows: std::ops::Range<usize>) -> f64 {
    let r = f.channel("range").unwrap();
    let v: Vec<f64> = rows.flat_map(|row| (0..f.width).map(move |c| row * f.width + c)).map(|i| r[i] as f64).filter(|x| *x > 0.0).collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn letters_taps_reproduce_the_cameras_distance_up_to_a_constant() {
    let Some(root) = measured_dir("mlx75027-tabletop").unwrap_or_else(|e| panic!("{e}")) else { return };
    let data = root.join("letters");
    let taps =
        MeasuredRecording::open_with_data(&shipped("mlx75027-tabletop/letters/recording.toml"), &data).unwrap_or_else(|e| panic!("{e}"));
    let dist =
        MeasuredRecording::open_with_data(&shipped("mlx75027-tabletop/letters/dist_amp.toml"), &data).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((taps.width(), taps.height(), taps.len()), (640, 385, 1));
    assert_eq!((dist.width(), dist.height()), (640, 385));
    let (ft, fd) = (taps.frame(0).unwrap(), dist.frame(0).unwrap());
    let amb = C / (2.0 * 60e6);
    let (rt, rd) = (ft.channel("range").unwrap(), fd.channel("range").unwrap());
    let mut diff: Vec<f64> = rt.iter().zip(rd).map(|(&t, &d)| wrapped(d as f64, t as f64, amb)).collect();
    let constant = median(&mut diff.clone());
    let mut dev: Vec<f64> = diff.iter_mut().map(|d| (*d - constant).abs()).collect();
    let mad = median(&mut dev);
    let within_50mm = dev.iter().filter(|d| **d < 0.05).count() as f64 / dev.len() as f64;
    let offset = taps.sidecar().distance.offset_m;
    eprintln!(
        "letters: dist_avg - taps range: median {:.4} m with the sidecar's offset_m {offset} (so dist_avg = taps' phase distance + {:.4} m), \
         median absolute deviation {:.1} mm, {:.1} % of pixels within 50 mm",
        constant,
        constant - offset,
        mad * 1e3,
        within_50mm * 100.0
    );
    // measured/README.md: a constant with a per-pixel spread of about +-17 mm.
    assert!(mad < 0.020, "MAD {mad}");
    // The shipped offset reproduces dist_avg.
    assert!(constant.abs() < 0.005, "{constant}");
    // amp_avg = hypot(p0 - p180, p270 - p90): the sidecar's scale 2.
    let (at, ad) = (ft.channel("amplitude").unwrap(), fd.channel("amplitude").unwrap());
    let mut ratio: Vec<f64> = at.iter().zip(ad).filter(|(_, d)| **d > 10.0).map(|(&t, &d)| t as f64 / d as f64).collect();
    let r = median(&mut ratio);
    eprintln!("letters: amplitude from taps / amp_avg: median {r:.4}");
    assert!((r - 1.0).abs() < 0.02, "{r}");
    // Upright after the flip: the wall (top rows) is farther than the table
    // in front of the camera (bottom rows).
    let (top, bottom) = (rows_mean(&fd, 0..40), rows_mean(&fd, 345..385));
    eprintln!("letters: mean range of the top 40 rows {top:.3} m, of the bottom 40 rows {bottom:.3} m");
    assert!(top > bottom + 0.2, "{top} {bottom}");
}

#[test]
fn emulation_npz_loads_as_480_by_640_with_the_wall_at_a_sensible_distance() {
    let Some(root) = measured_dir("mlx75027-tabletop").unwrap_or_else(|e| panic!("{e}")) else { return };
    let rec = MeasuredRecording::open_with_data(&shipped("mlx75027-tabletop/emulation/recording.toml"), &root.join("emulation"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((rec.width(), rec.height(), rec.len()), (640, 480, 1));
    let f = rec.frame(0).unwrap();
    let r = f.channel("range").unwrap();
    assert!(r.iter().all(|x| x.is_finite()));
    // The wall behind the blocks fills the top rows.
    let mut wall: Vec<f64> = (0..40).flat_map(|row| (0..640).map(move |c| r[row * 640 + c] as f64)).collect();
    let wall_m = median(&mut wall);
    let mut all: Vec<f64> = r.iter().map(|&x| x as f64).collect();
    let (lo, mid, hi) = {
        all.sort_by(f64::total_cmp);
        (all[all.len() / 20], all[all.len() / 2], all[all.len() * 19 / 20])
    };
    let amp = f.channel("amplitude").unwrap();
    let amp_max = amp.iter().cloned().fold(0.0f32, f32::max);
    eprintln!(
        "emulation: median range of the top 40 rows (the wall) {wall_m:.3} m; range 5/50/95 % {lo:.3} / {mid:.3} / {hi:.3} m; amplitude max {amp_max}"
    );
    assert!(wall_m > 0.3 && wall_m < 1.5, "{wall_m}");
    assert!(hi < 1.0 && lo > -0.1, "{lo} {hi}");
    assert!(rec.describe().starts_with("measured Melexis MLX75027 (EVK75027), 940 nm, 1 frame of 640 x 480"), "{}", rec.describe());
}
