//! `diagnose --twin pipe:DIAMETER`: a recording without poses (measured
//! NumPy arrays with their sidecar) of a camera standing still in a pipe,
//! diagnosed against a twin derived from its own frames. The frames are
//! rendered with the camera off the pipe's axis and tilted, so the derived
//! pose has something to find, and a range offset is hidden in them.

use std::path::{Path, PathBuf};
use tofpipe_core::frame::Frame;
use tofpipe_eval::diagnose::{self, Holdout, Options};
use tofpipe_sim::output::{RenderOptions, render_dataset};

const SMALL: [&str; 4] = ["optics.width=88", "optics.height=72", "optics.pixel_pitch_m=80e-6", "sensor.multipath.enabled=false"];
const FRAMES: usize = 6;

/// A straight 0.40 m pipe; the camera 3 cm right of and 2 cm above the
/// axis, yawed by 4 and pitched by 2 degrees, six frames at one pose.
fn scene(dir: &Path) -> PathBuf {
    let mut s = String::from(
        "format = \"tofpipe-scene\"\nversion = 1\nname = \"still\"\nseed = 3\n\n[defaults]\ndiameter_m = 0.40\nalbedo = 0.5\n\n\
         [[nodes]]\nid = \"a\"\nposition = [0.0, 0.0, 0.0]\nend = \"open\"\n\n\
         [[nodes]]\nid = \"b\"\nposition = [6.0, 0.0, 0.0]\nend = \"open\"\n\n\
         [[pipes]]\nid = \"p\"\nfrom = \"a\"\nto = \"b\"\n\n[trajectory]\n",
    );
    let (yaw, pitch) = (4f64.to_radians(), 2f64.to_radians());
    let look = [1.0 + pitch.cos() * yaw.cos(), -0.03 - yaw.sin(), 0.02 + pitch.sin()];
    for i in 0..FRAMES {
        s += &format!(
            "[[trajectory.poses]]\nposition = [1.0, -0.03, 0.02]\nlook_at = [{:.6}, {:.6}, {:.6}]\ntime_s = {}\n\n",
            look[0],
            look[1],
            look[2],
            i as f64 * 0.1
        );
    }
    let p = dir.join("still.toml");
    std::fs::write(&p, s).unwrap();
    p
}

fn npy(path: &Path, shape: [usize; 3], data: &[f32]) {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, {}), }}", shape[0], shape[1], shape[2]);
    let mut header = dict.into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend((header.len() as u16).to_le_bytes());
    b.extend(header);
    for v in data {
        b.extend(v.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

/// Renders the frames with `offset_m` added to every valid range and
/// writes them as a recording: `range.npy`, `amplitude.npy`,
/// `recording.toml`.
fn recording(dir: &Path, offset_m: f32, hidden: &[&str], seed: u64) -> PathBuf {
    let data = dir.join("rendered");
    render_dataset(
        &RenderOptions {
            scene: scene(dir),
            out: data.clone(),
            camera: "sr3000".into(),
            sets: SMALL.iter().chain(hidden).map(|s| s.to_string()).collect(),
            frames: None,
            seed: Some(seed),
            previews: false,
            cancel: None,
        },
        &|_, _| {},
    )
    .unwrap();
    let (mut range, mut amp) = (Vec::new(), Vec::new());
    let (mut w, mut h) = (0, 0);
    for i in 0..FRAMES {
        let f = Frame::read_exr(&data.join(format!("frames/{i:06}.exr"))).unwrap();
        (w, h) = (f.width, f.height);
        let a = f.channel("amplitude").unwrap();
        for (r, a) in f.channel("range").unwrap().iter().zip(a) {
            range.push(if *r > 0.0 && *a > 0.0 { r + offset_m } else { *r });
        }
        amp.extend_from_slice(a);
    }
    let rec = dir.join("recording");
    std::fs::create_dir_all(&rec).unwrap();
    npy(&rec.join("range.npy"), [FRAMES, h, w], &range);
    npy(&rec.join("amplitude.npy"), [FRAMES, h, w], &amp);
    let sidecar = rec.join("recording.toml");
    std::fs::write(
        &sidecar,
        "format = \"tofpipe-measured\"\nversion = 1\nsensor = \"sr3000 model, rendered\"\nmodulation_hz = 20e6\n\n\
         [arrays]\ndistance = \"range.npy\"\namplitude = \"amplitude.npy\"\n\n[distance]\nunit = \"m\"\nkind = \"radial\"\n",
    )
    .unwrap();
    sidecar
}

fn opts(measured: PathBuf, twin: &str) -> Options {
    Options {
        measured,
        twin: Some(twin.into()),
        camera: "sr3000".into(),
        sets: SMALL.iter().map(|s| s.to_string()).collect(),
        holdout: Holdout::parse("every:3").unwrap(),
        out: None,
        progress: false,
    }
}

fn show(d: &diagnose::Diagnosis) -> Vec<String> {
    for c in &d.causes {
        eprintln!("  named {} {:?} explained {:.3} criterion {:.1}", c.cause, c.parameters, c.explained_fraction, c.criterion_delta);
    }
    d.causes.iter().map(|c| c.cause.clone()).collect()
}

/// Vignetting changes the amplitude alone, so the pose fitted to the
/// ranges is the true one and the cause stands out as on a dataset's twin.
#[test]
fn hidden_vignetting_is_found_against_a_twin_derived_from_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar = recording(dir.path(), 0.0, &["sensor.vignetting.exponent=6.0"], 11);
    let out = dir.path().join("diagnosis");
    let d = diagnose::run(&Options { out: Some(out.clone()), ..opts(sidecar, "pipe:0.40") }).unwrap();
    let names = show(&d);
    let first = d.causes.first().expect("a cause");
    assert_eq!(first.cause, "vignetting", "{names:?}");
    // The 20 % on the main parameter: the exponent went from 4 to 6.
    let change = first.parameters[&first.main_parameter];
    assert!((change - 2.0).abs() < 0.2 * 2.0, "exponent change {change}");
    assert!(first.held_out.rms_after <= 0.5 * first.held_out.rms_before, "{:?}", first.held_out);
    // No range cause: the derived pose leaves no structure in the range.
    assert!(!names.iter().any(|n| ["range_offset", "wiggling", "amplitude_bias", "fpn"].contains(&n.as_str())), "{names:?}");
    // The twin is written beside the diagnosis and loads as a scene.
    tofpipe_sim::scene::Scene::load(&out.join("twin.toml")).unwrap();
}

/// A range offset moves the wall's points along their rays, which no pipe
/// pose reproduces: the pose fitted to such frames is off, and part of the
/// offset goes into it. The offset is still what the range residual holds
/// (its intercept), but the cause named for it may be `amplitude_bias`,
/// whose intercept is the offset. The test holds that figure, not the name.
#[test]
fn a_hidden_range_offset_shows_in_the_intercept_of_the_named_range_cause() {
    let dir = tempfile::tempdir().unwrap();
    let hidden = 0.05;
    let sidecar = recording(dir.path(), hidden as f32, &[], 13);
    let d = diagnose::run(&opts(sidecar, "pipe:0.40")).unwrap();
    let names = show(&d);
    let first = d.causes.first().expect("a cause");
    let offset = match first.cause.as_str() {
        "range_offset" => first.parameters["offset_m"],
        "amplitude_bias" => first.parameters["intercept_m"],
        other => panic!("first cause {other}: {names:?}"),
    };
    assert!((offset - hidden).abs() < 0.2 * hidden, "offset {offset}");
    assert!(first.held_out.rms_after <= 0.5 * first.held_out.rms_before, "{:?}", first.held_out);
}

#[test]
fn a_twin_of_the_wrong_diameter_does_not_match() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar = recording(dir.path(), 0.0, &[], 12);
    let e = diagnose::run(&opts(sidecar.clone(), "pipe:0.80")).unwrap_err().to_string();
    assert!(e.contains("twin does not match"), "{e}");
    let e = diagnose::run(&opts(sidecar, "pipe:big")).unwrap_err().to_string();
    assert!(e.contains("pipe:0.40"), "{e}");
}

/// The derived pose is close, not exact: on a clean camera the amplitude
/// pattern of what is left of its error can pass the criterion as a
/// vignetting change. It must stay negligible: under 0.1 in the exponent
/// (5 % of the change the vignetting test hides), and no range cause.
#[test]
fn a_clean_camera_names_nothing_of_consequence_against_a_derived_twin() {
    let dir = tempfile::tempdir().unwrap();
    let sidecar = recording(dir.path(), 0.0, &[], 14);
    let d = diagnose::run(&opts(sidecar, "pipe:0.40")).unwrap();
    let names = show(&d);
    for c in &d.causes {
        assert_eq!(c.cause, "vignetting", "{names:?}");
        assert!(c.parameters["exponent_change"].abs() < 0.1, "{:?}", c.parameters);
    }
}
