//! `tofpipe diagnose` on the Melexis MLX75027 table-top sets of
//! `../shared/measured/mlx75027-tabletop` (`emulation`: the camera's
//! distance and amplitude; `letters`: four raw taps), through the
//! `mlx75027` profile. Each set is ONE averaged frame, so the noise law is
//! fitted to the spatial spread (docs/diagnose.md, "Single averaged
//! frames").
//!
//! For each direction (fit on emulation, check on letters, and the other
//! way round):
//!
//! 1. `diagnose --measured <sidecar> --camera mlx75027 --holdout
//!    recording:<other sidecar>` fits the law to the spatial spread and
//!    says so.
//! 2. Frames simulated through the mlx75027 profile as given ("before")
//!    and with the fitted noise parameters ("after"): a grey wall filling
//!    the view at three distances and four albedos, one frame per pose,
//!    binned with the same spatial statistic, compared bin by bin with the
//!    held-out set. The full table is printed (`--nocapture`).
//!
//! The targets (median over bins of |sigma_sim / sigma_meas - 1|
//! within 30 %, every bin within 2x) are asserted where they hold: on the
//! set the law was fitted on. Across the sets they cannot hold: the two
//! averaged frames' spreads at one amplitude differ by 3 - 10x (see the
//! asserts below and docs/diagnose.md), which no single law describes.
//!
//! Bad input: a truncated `.npz` and a sidecar with an unknown key give
//! errors naming the file (and line and key).
//!
//! The tests skip with a message when the measured folder is absent
//! (`tofpipe_core::testdata`; `TOFPIPE_REQUIRE_MEASURED=1` fails instead).

mod common;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tofpipe_eval::diagnose::spatial::{self, Image, Selection};
use tofpipe_eval::diagnose::spread::{self, Bin, FrameView};
use tofpipe_eval::diagnose::{self, Holdout, Options};
use tofpipe_sim::profile::{C, CameraProfile};
use tofpipe_sim::render::Renderer;
use tofpipe_sim::scene::Scene;
use tofpipe_sim::sensor::Sensor;

/// Wall distances (m; the farthest corner, 1.6 / cos 45 deg = 2.26 m,
/// stays inside the 2.498 m ambiguity range) and albedos of the simulated
/// frames: amplitudes of about 2 - 3000 counts, the sets' range.
const DISTANCES_M: [f64; 3] = [0.5, 0.9, 1.6];
const ALBEDOS: [f64; 4] = [0.02, 0.08, 0.3, 1.0];
/// The targets.
const MEDIAN_TARGET: f64 = 0.30;
const BIN_FACTOR_TARGET: f64 = 2.0;
/// The sets' sidecars, shipped in the repository, and their data folders.
const SETS: [(&str, &str); 2] = [("emulation", "recording.toml"), ("letters", "recording.toml")];

fn shipped(set: &str, file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../core/measured/mlx75027-tabletop").join(set).join(file)
}

/// A folder with a copy of the sidecar and links to the read-only data
/// (a sidecar reads its arrays from its own folder).
fn staged(tmp: &Path, root: &Path, set: &str, file: &str) -> PathBuf {
    let dir = tmp.join(set);
    std::fs::create_dir_all(&dir).unwrap();
    for e in std::fs::read_dir(root.join(set)).unwrap() {
        let p = e.unwrap().path();
        let link = dir.join(p.file_name().unwrap());
        if !link.exists() {
            std::os::unix::fs::symlink(&p, &link).unwrap();
        }
    }
    let sidecar = dir.join(file);
    std::fs::copy(shipped(set, file), &sidecar).unwrap();
    sidecar
}

fn wall_scene(dir: &Path, albedo: f64) -> PathBuf {
    common::wall_scene(dir, albedo, &DISTANCES_M)
}

/// The spatial bins of one simulated frame per pose through each profile
/// (one light image per pose, read out once per profile).
fn simulated(dir: &Path, profiles: &[&CameraProfile]) -> Vec<BTreeMap<i64, Bin>> {
    let mut diffs: Vec<Vec<spatial::Difference>> = vec![Vec::new(); profiles.len()];
    let p0 = profiles[0];
    let angle = p0.optics.pixel_pitch_m / p0.optics.focal_length_m;
    for albedo in ALBEDOS {
        let scene = Scene::load(&wall_scene(dir, albedo)).unwrap();
        let r = Renderer::new(&scene, p0.clone()).unwrap();
        for i in 0..DISTANCES_M.len() {
            let pose = r.pose(i).unwrap();
            let (light, _) = r.render_light(&pose, 7, i as u64);
            for (k, p) in profiles.iter().enumerate() {
                let sensor = Sensor::new(&p.sensor, p.modulation_hz, &p.camera());
                let o = sensor.read_out(&light, 11, i as u64);
                let img =
                    Image { view: FrameView { range: &o.range, amplitude: &o.amplitude }, width: p.optics.width, height: p.optics.height };
                let sel = Selection {
                    gate_counts: p.sensor.confidence.min_amplitude_counts,
                    ambiguity_m: C / (2.0 * p.modulation_hz),
                    amplitude_exponent: 0.0,
                    pixel_angle_rad: angle,
                    columns: (0, p.optics.width),
                };
                diffs[k].extend(spatial::differences(&img, &sel));
            }
        }
    }
    diffs.into_iter().map(|d| spatial::bins_of_differences(d, angle).into_iter().map(|b| (b.index, b)).collect()).collect()
}

/// Median over bins of |ratio - 1| and the largest factor.
fn figures(ratios: &[f64]) -> (f64, f64) {
    let mut dev: Vec<f64> = ratios.iter().map(|r| (r - 1.0).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let worst = ratios.iter().map(|r| r.max(1.0 / r)).fold(1.0, f64::max);
    (dev[dev.len() / 2], worst)
}

/// Prints the bin table of `rows` (amplitude, measured sigma) against the
/// simulations; returns the ratios before and after.
fn compare(label: &str, rows: &[(f64, f64)], sims: &[BTreeMap<i64, Bin>]) -> (Vec<f64>, Vec<f64>) {
    println!("  {label}");
    println!(
        "  {:>4} {:>9} {:>10} {:>10} {:>10} {:>7} {:>7}",
        "bin", "amplitude", "measured", "sim before", "sim after", "before", "after"
    );
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for &(amp, sigma) in rows {
        let k = spread::bin_index(amp);
        let (Some(b), Some(a)) = (sims[0].get(&k), sims[1].get(&k)) else {
            println!("  {k:>4} {amp:>9.1} {:>7.2} mm  (no simulated pixels at this amplitude)", 1e3 * sigma);
            continue;
        };
        let (rb, ra) = (b.sigma_m / sigma, a.sigma_m / sigma);
        println!("  {k:>4} {amp:>9.1} {:>7.2} mm {:>7.2} mm {:>7.2} mm {rb:>7.2} {ra:>7.2}", 1e3 * sigma, 1e3 * b.sigma_m, 1e3 * a.sigma_m);
        before.push(rb);
        after.push(ra);
    }
    let ((mb, wb), (ma, wa)) = (figures(&before), figures(&after));
    println!(
        "  {} bins: median |sigma_sim / sigma_meas - 1| {:.1} % before, {:.1} % after; largest factor {wb:.2} before, {wa:.2} after",
        after.len(),
        100.0 * mb,
        100.0 * ma
    );
    (before, after)
}

#[test]
fn the_mlx75027_spatial_noise_law_fitted_on_one_set_against_the_other() {
    let Some(root) = tofpipe_core::testdata::measured_dir("mlx75027-tabletop").unwrap() else { return };
    let t0 = std::time::Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let sidecars: Vec<PathBuf> = SETS.iter().map(|(s, f)| staged(tmp.path(), &root, s, f)).collect();
    // the wall frames are rendered once per fit: multipath off (it changes
    // the range smoothly across the wall, not between neighbours; 16
    // indirect samples a pixel would add a minute)
    let fast = |sets: &[String]| {
        let mut s = sets.to_vec();
        s.push("sensor.multipath.enabled=false".into());
        CameraProfile::load("mlx75027", &s).unwrap()
    };
    for (fit, check) in [(0usize, 1usize), (1, 0)] {
        let (fname, cname) = (SETS[fit].0, SETS[check].0);
        let d = diagnose::run(&Options {
            measured: sidecars[fit].clone(),
            camera: "mlx75027".into(),
            holdout: Holdout::Recording(sidecars[check].clone()),
            ..Options::default()
        })
        .unwrap_or_else(|e| panic!("{fname}: {e}"));
        println!("fit on {fname}, check on {cname}: {}", d.twin);
        assert!(d.twin.contains("fitted to the spatial spread"), "{}", d.twin);
        for c in &d.candidates {
            if c.cause == "noise" {
                println!("  noise candidate: {} (criterion {:.1}, explained {:.3})", c.verdict, c.criterion_delta, c.explained_fraction);
            }
        }
        let table = d.spread.as_ref().unwrap_or_else(|| panic!("{fname}: no spread table"));
        let named = d.causes.iter().find(|c| c.cause == "noise");
        let sets = match named {
            Some(c) => {
                println!(
                    "  named: electrons_per_count {:.3}, read_noise_e {:.2}; held-out rms of ln spread {:.3} -> {:.3}",
                    c.parameters["electrons_per_count"], c.parameters["read_noise_e"], c.held_out.rms_before, c.held_out.rms_after
                );
                for n in &c.notes {
                    println!("  note: {n}");
                }
                c.profile_sets.clone()
            }
            None => panic!("{fname}: noise not named: {:?}", d.candidates),
        };
        let sims = simulated(tmp.path(), &[&fast(&[]), &fast(&sets)]);
        let rows = |r: &[diagnose::SpreadRow]| r.iter().map(|x| (x.amplitude, x.sigma_m)).collect::<Vec<_>>();
        let (tb, ta) = compare(&format!("the fitted set ({fname})"), &rows(&table.train), &sims);
        let (hb, ha) = compare(&format!("the held-out set ({cname})"), &rows(&table.held_out), &sims);
        assert!(ta.len() * 2 >= table.train.len() && ha.len() * 2 >= table.held_out.len(), "{fname}: too few simulated bins");
        let ((mtb, _), (mta, wta)) = (figures(&tb), figures(&ta));
        let ((mhb, _), (mha, wha)) = (figures(&hb), figures(&ha));
        println!(
            "  fitted set: median {:.1} % -> {:.1} %, worst {wta:.2}; held-out: median {:.1} % -> {:.1} %, worst {wha:.2}",
            100.0 * mtb,
            100.0 * mta,
            100.0 * mhb,
            100.0 * mha
        );
        // The two sets at the amplitudes both have: the measured spread of
        // the emulation set over the letters set's.
        let by = |r: &[diagnose::SpreadRow]| r.iter().map(|x| (spread::bin_index(x.amplitude), x.sigma_m)).collect::<BTreeMap<_, _>>();
        let (e, l) = if fit == 0 { (by(&table.train), by(&table.held_out)) } else { (by(&table.held_out), by(&table.train)) };
        let mut ratio: Vec<f64> = e.iter().filter_map(|(k, se)| l.get(k).map(|sl| se / sl)).collect();
        ratio.sort_by(f64::total_cmp);
        let (lo, mid, hi) = (ratio[0], ratio[ratio.len() / 2], ratio[ratio.len() - 1]);
        println!("  sigma emulation / sigma letters over {} common bins: {lo:.2} - {hi:.2}, median {mid:.2}", ratio.len());
        if fit == 0 {
            // The law fitted on the emulation set meets the targets
            // on that set (the frames it was fitted on).
            assert!(mta <= MEDIAN_TARGET && wta <= BIN_FACTOR_TARGET, "emulation: median {mta}, worst {wta}");
            // On the letters set it is closer than the profile as given,
            // in the simulated frames and in the held-out rms of the log
            // spread.
            assert!(mha < mhb, "letters: median {mha} against {mhb}");
            let c = named.unwrap();
            assert!(c.held_out.rms_after < c.held_out.rms_before, "{:?}", c.held_out);
            // ... but far from the targets: the letters frame spreads
            // about 3x less than the emulation frame at one amplitude
            // (assumed threshold 2.5: the median ratio is 3.1)
            assert!(mid > 2.5, "the sets agree better than documented: median ratio {mid}");
        } else {
            // The letters set's spread is flat (0.8 - 2 mm) over 40 - 900
            // counts: the law meets the median target on it, not the
            // per-bin one (its low-amplitude bins, 1 mm measured, get 3 -
            // 4 mm), and is farther from the emulation set than the
            // profile as given.
            assert!(mta <= MEDIAN_TARGET, "letters: median {mta}");
            assert!(mta < mtb && wta > BIN_FACTOR_TARGET && mha > mhb, "letters: {mta} {mtb} {wta} {mha} {mhb}");
        }
    }
    println!("run time {:.1} s", t0.elapsed().as_secs_f64());
}

/// The letters set's own calibration: its `dist_avg` less the phase
/// distance of its taps, after the constant, and that map's pixel-to-pixel
/// part; the walls' amplitudes of the two sets.
#[test]
fn the_letters_sets_per_pixel_calibration_and_the_sets_amplitudes() {
    let Some(root) = tofpipe_core::testdata::measured_dir("mlx75027-tabletop").unwrap() else { return };
    use tofpipe_core::measured::MeasuredRecording;
    let open = |set: &str, file: &str| MeasuredRecording::open_with_data(&shipped(set, file), &root.join(set)).unwrap().frame(0).unwrap();
    let (taps, dist) = (open("letters", "recording.toml"), open("letters", "dist_amp.toml"));
    let (rt, rd) = (taps.channel("range").unwrap(), dist.channel("range").unwrap());
    let amb = C / 120e6;
    let map: Vec<f64> = rt.iter().zip(rd).map(|(&t, &d)| ((d as f64 - t as f64 + amb / 2.0).rem_euclid(amb)) - amb / 2.0).collect();
    let mut sorted = map.clone();
    sorted.sort_by(f64::total_cmp);
    let c = sorted[sorted.len() / 2];
    let near = |p: usize| (map[p] - c).abs() < 0.05;
    let (rms_all, _) = spatial::map_spread(&map, taps.width, |_| true);
    let (rms, pixel) = spatial::map_spread(&map, taps.width, near);
    let share = (0..map.len()).filter(|&p| near(p)).count() as f64 / map.len() as f64;
    println!(
        "letters: dist_avg - taps' phase distance: constant {c:.4} m; rms about it {:.1} mm over every pixel, {:.1} mm over the {:.1} % within 50 mm; pixel-to-pixel part {:.2} mm",
        1e3 * rms_all,
        1e3 * rms,
        100.0 * share,
        1e3 * pixel
    );
    // shared/measured/README.md: about +-17 mm; the pixel-to-pixel part is
    // under the letters frame's 1 - 2 mm spatial spread
    assert!(rms > 0.005 && rms < 0.03, "rms {rms}");
    assert!(pixel < 0.002, "pixel part {pixel}");
    // The walls (the top 40 rows): amplitude times r^2, the reflectance
    // times the camera's responsivity, if both were read out alike.
    for (set, file) in [("emulation", "recording.toml"), ("letters", "recording.toml")] {
        let f = open(set, file);
        let (r, a) = (f.channel("range").unwrap(), f.channel("amplitude").unwrap());
        let mut v: Vec<f64> = (0..40 * f.width).filter(|&p| r[p] > 0.0).map(|p| a[p] as f64 * (r[p] as f64).powi(2)).collect();
        let mut rr: Vec<f64> = (0..40 * f.width).filter(|&p| r[p] > 0.0).map(|p| r[p] as f64).collect();
        v.sort_by(f64::total_cmp);
        rr.sort_by(f64::total_cmp);
        println!("{set}: wall (top 40 rows) at {:.3} m: median amplitude * r^2 = {:.1} counts m^2", rr[rr.len() / 2], v[v.len() / 2]);
    }
}

/// Bad input through `diagnose`: a cut `.npz` names the file; a sidecar
/// key the format does not have names the file, its line and the key.
#[test]
fn a_truncated_npz_and_an_unknown_sidecar_key_are_clear_errors() {
    let Some(root) = tofpipe_core::testdata::measured_dir("mlx75027-tabletop").unwrap() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let run = |sidecar: &Path| {
        diagnose::run(&Options { measured: sidecar.to_path_buf(), camera: "mlx75027".into(), ..Options::default() })
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let cut = tmp.path().join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    let bytes = std::fs::read(root.join("emulation/dist_amp.npz")).unwrap();
    std::fs::write(cut.join("dist_amp.npz"), &bytes[..bytes.len() / 2]).unwrap();
    let sidecar = cut.join("recording.toml");
    std::fs::copy(shipped("emulation", "recording.toml"), &sidecar).unwrap();
    let e = run(&sidecar);
    println!("truncated: {e}");
    assert!(e.contains(&cut.join("dist_amp.npz").display().to_string()), "{e}");

    let odd = tmp.path().join("odd");
    let sidecar = staged(&odd, &root, "emulation", "recording.toml");
    let mut text = std::fs::read_to_string(&sidecar).unwrap();
    assert!(text.ends_with('\n'));
    // the last table is [amplitude]: the key lands there
    text += "colour = \"red\"\n";
    let line = text.lines().count();
    std::fs::write(&sidecar, &text).unwrap();
    let e = run(&sidecar);
    println!("unknown key: {e}");
    assert!(e.contains(&format!("recording.toml:{line}:")) && e.contains("colour"), "{e}");
}
