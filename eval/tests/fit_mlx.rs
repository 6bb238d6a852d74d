//! `tofpipe fit` on the real MLX75027 table-top frames of
//! `../shared/measured/mlx75027-tabletop` (wooden blocks on a table before
//! a wall; one averaged 640 x 480 frame). Skips with a message when the
//! measured data is absent (a public clone), unless
//! `TOFPIPE_REQUIRE_MEASURED=1`.
//!
//! What holds today (docs/tabletop.md, "Real MLX75027 table-top frames"):
//! the wall comes out as large planes; the recording has no lens and the
//! `mlx75027` profile's assumed pinhole bends it, so it splits in two, the
//! table is not found and no block is. The test holds the figures that
//! stand and prints every primitive found.

use std::path::{Path, PathBuf};
use tofpipe_eval::fit_cmd::{FitArgs, Mode, fit};

#[test]
fn the_automatic_mode_on_the_mlx75027_table_top() {
    let Some(root) = tofpipe_core::testdata::measured_dir("mlx75027-tabletop").unwrap() else { return };
    let sidecar = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../core/measured/mlx75027-tabletop/emulation/recording.toml");
    let tmp = tempfile::tempdir().unwrap();
    let a = FitArgs {
        data: sidecar,
        frame: 0,
        mode: Mode::Auto,
        kind: None,
        seed_pixel: None,
        radius_m: None,
        axis: None,
        sigma_m: 0.004,
        decimation: Some(2),
        calibration: None,
        known_plane: None,
        camera: Some("mlx75027".into()),
        data_dir: Some(root.join("emulation")),
        out: tmp.path().join("fit"),
    };
    let o = fit(&a).unwrap();
    let mut found: Vec<_> = o.found.iter().collect();
    found.sort_by_key(|f| std::cmp::Reverse(f.pixels.len()));
    for f in &found {
        println!("{:<8} {:>6} px  rms {:.1} mm  centre {:.3?}", f.kind(), f.pixels.len(), f.rms_m * 1e3, f.shape.centre().to_array());
    }
    // The wall: the two largest primitives are planes of at least a
    // twentieth of the frame each (measured: 30 308 and 30 171 of 307 200
    // pixels, the wall split in two), flat within 6 mm rms (measured 5.4
    // and 5.2; the averaged frame's noise is about 1 mm, the rest is the
    // wrong lens's bend).
    let n = (o.frame.camera.width * o.frame.camera.height) as f64;
    for f in found.iter().take(2) {
        assert_eq!(f.kind(), "plane");
        assert!(f.pixels.len() as f64 > 0.05 * n, "{} px", f.pixels.len());
        assert!(f.rms_m < 0.006, "{} m", f.rms_m);
    }
    // The folder is written as for any frame.
    let doc = tofpipe_eval::fit_cmd::output::document(&a, &o);
    tofpipe_eval::fit_cmd::output::write(Path::new(&a.out), &doc, &o).unwrap();
    assert!(a.out.join("overlay.png").is_file());
}
