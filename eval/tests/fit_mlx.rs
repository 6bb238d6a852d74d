//! The plane self-calibration and `tofpipe fit` on the real MLX75027
//! table-top frame of `../shared/measured/mlx75027-tabletop` (wooden
//! blocks on a table before a wall; one averaged 640 x 480 frame). Skips
//! with a message when the measured data is absent (a public clone),
//! unless `TOFPIPE_REQUIRE_MEASURED=1`.
//!
//! The recording has no lens and its range offset (624.5 mm, the source's
//! own constant) is a phase convention: with the `mlx75027` profile's
//! assumed pinhole the wall bends by 22 mm rms and splits. The lens and the
//! offset are fitted to the wall and the table (`calibrate --planes`),
//! then the automatic mode runs on the corrected frame
//! (docs/tabletop.md, "Real MLX75027 table-top frames").

use std::path::{Path, PathBuf};
use tofpipe_eval::calibrate_planes::{PlanesArgs, run};
use tofpipe_eval::fit_cmd::{FitArgs, fit};

/// The wall above the blocks and the table before them (columns C0..C1,
/// rows R0..R1), as the README's command gives them.
const PLANES: &str = "150,15,530,180;150,380,490,470";

fn sidecar() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../core/measured/mlx75027-tabletop/emulation/recording.toml")
}

fn fit_args(data_dir: &Path, calibration: Option<String>, out: PathBuf) -> FitArgs {
    FitArgs {
        sigma_m: 0.003,
        decimation: Some(2),
        smooth: 3,
        edge_floor_m: 0.012,
        calibration,
        camera: Some("mlx75027".into()),
        data_dir: Some(data_dir.to_path_buf()),
        ..FitArgs::new(sidecar(), out)
    }
}

#[test]
fn planes_calibrate_the_lens_and_the_automatic_mode_finds_wall_table_and_blocks() {
    let Some(root) = tofpipe_core::testdata::measured_dir("mlx75027-tabletop").unwrap() else { return };
    let data_dir = root.join("emulation");
    let tmp = tempfile::tempdir().unwrap();
    let (lens, range) = (tmp.path().join("lens.toml"), tmp.path().join("range.toml"));
    let summary = run(&PlanesArgs {
        data: sidecar(),
        frame: 0,
        data_dir: Some(data_dir.clone()),
        camera: Some("mlx75027".into()),
        planes: PLANES.into(),
        perpendicular: Some("0-1".into()),
        fit_k2: true,
        out: lens.clone(),
        range_out: Some(range.clone()),
    })
    .unwrap();
    println!("{summary}");
    let cam = tofpipe_core::intrinsics::IntrinsicsCalibration::load(&lens).unwrap().camera();
    let cal = tofpipe_core::calibration::RangeCalibration::load(&range).unwrap();
    // A wide lens (measured: fx 374.7 px, 107 degrees across) with barrel
    // distortion (k1 -0.30): the image circle of the frame's vignetting
    // is narrower than the sensor. The offset puts the table's nearest
    // pixels at the camera's feet, not behind it (measured +261 mm; with
    // the source's constant alone the bottom rows read 0 to -9 mm).
    assert!((330.0..420.0).contains(&cam.fx), "fx {}", cam.fx);
    assert!(cam.distortion.k1 < -0.1, "k1 {}", cam.distortion.k1);
    let offset = cal.offset_m[0] as f64;
    assert!((0.15..0.35).contains(&offset), "offset {offset}");

    let o = fit(&fit_args(&data_dir, Some(format!("{},{}", lens.display(), range.display())), tmp.path().join("fit"))).unwrap();
    let mut found: Vec<_> = o.found.iter().collect();
    found.sort_by_key(|f| std::cmp::Reverse(f.pixels.len()));
    for f in &found {
        println!("{:<8} {:>6} px  rms {:.1} mm  centre {:.3?}", f.kind(), f.pixels.len(), f.rms_m * 1e3, f.shape.centre().to_array());
    }
    let n = (o.frame.camera.width * o.frame.camera.height) as f64;
    // The wall: one plane of a quarter of the frame or more (measured
    // 100 944 of 307 200 pixels), flat within 4 mm rms (measured 2.9; the
    // per-pixel noise after three smoothing passes is about 2 mm), about
    // 0.64 m away and facing the camera.
    let wall = found[0];
    assert_eq!(wall.kind(), "plane");
    assert!(wall.pixels.len() as f64 > 0.25 * n, "{} px", wall.pixels.len());
    assert!(wall.rms_m < 0.004, "{} m", wall.rms_m);
    let c = wall.shape.centre();
    assert!((0.5..0.8).contains(&c.z), "wall at {c:?}");
    // The table: the next plane, below the camera's axis (+y is down) and
    // nearer, at least a tenth of the frame (measured 36 034 pixels, rms
    // 4.4 mm; its right part is a second plane of 16 102).
    let table = found[1];
    assert_eq!(table.kind(), "plane");
    assert!(table.pixels.len() as f64 > 0.1 * n, "{} px", table.pixels.len());
    assert!(table.shape.centre().y > 0.05 && table.shape.centre().z < c.z, "table at {:?}", table.shape.centre());
    // A block: the tall round block at the right is a cylinder of hand
    // size standing on the table (measured r 16.5 mm, 2 277 px, rms 1.0).
    let cyl = found.iter().find(|f| f.kind() == "cylinder").expect("a cylinder");
    let tofpipe_core::primitives::auto::Shape::Cylinder(c) = cyl.shape else { unreachable!() };
    let r = c.radius;
    assert!((0.01..0.03).contains(&r), "r {r}");
    assert!(cyl.rms_m < 0.003, "{} m", cyl.rms_m);
    // The folder is written as for any frame.
    let a = fit_args(&data_dir, None, tmp.path().join("fit"));
    let doc = tofpipe_eval::fit_cmd::output::document(&a, &o);
    tofpipe_eval::fit_cmd::output::write(Path::new(&a.out), &doc, &o).unwrap();
    assert!(a.out.join("overlay.png").is_file());
}

#[test]
fn without_the_plane_calibration_the_wall_splits() {
    // The profile's assumed pinhole and the source's offset alone: no
    // plane holds a tenth of the frame (measured: the largest 21 094 of
    // 307 200 pixels) and the bent middle of the wall is taken as a cone
    // (69 191 pixels): the case the calibration is for.
    let Some(root) = tofpipe_core::testdata::measured_dir("mlx75027-tabletop").unwrap() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let o = fit(&fit_args(&root.join("emulation"), None, tmp.path().join("fit"))).unwrap();
    let n = (o.frame.camera.width * o.frame.camera.height) as f64;
    let largest_plane = o.found.iter().filter(|f| f.kind() == "plane").map(|f| f.pixels.len()).max().unwrap_or(0);
    assert!((largest_plane as f64) < 0.1 * n, "{largest_plane} px");
}
