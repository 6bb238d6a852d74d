//! Validation of what a user writes before any frame is read: every numeric
//! field of a navigation configuration (TOML) and the camera of a
//! `dataset.json`, each error naming the file, the line and the field.

use std::path::{Path, PathBuf};
use tofpipe_core::camera::CameraModel;
use tofpipe_core::config::NavConfig;
use tofpipe_core::dataset::{CameraInfo, Dataset, DatasetMeta, FORMAT, FrameMeta, FrameTruth, Pose, VERSION};

/// Every numeric leaf `(section, key, is_integer)` of the configuration,
/// read off the serialised defaults: independent of the validation's own
/// list of fields, so a field it forgets fails the test below.
fn numeric_fields() -> Vec<(String, String, bool)> {
    let table = toml::Table::try_from(NavConfig::default()).unwrap();
    let mut out = Vec::new();
    for (section, v) in &table {
        for (key, v) in v.as_table().unwrap() {
            match v {
                toml::Value::Float(_) => out.push((section.clone(), key.clone(), false)),
                // Any integer is a valid seed.
                toml::Value::Integer(_) if key == "seed" => {}
                toml::Value::Integer(_) => out.push((section.clone(), key.clone(), true)),
                // Booleans and names (enums) are checked by serde; see
                // `a_misspelt_name_is_refused_with_the_valid_ones`.
                toml::Value::Boolean(_) | toml::Value::String(_) => {}
                other => panic!("{section}.{key}: unexpected {other:?}"),
            }
        }
    }
    out
}

fn parse(text: &str) -> Result<NavConfig, String> {
    NavConfig::from_toml_str(text, Path::new("cfg.toml")).map_err(|e| e.to_string())
}

#[test]
fn a_misspelt_name_is_refused_with_the_valid_ones() {
    let e = parse("# edge\n[landmarks]\nedge_estimate = \"lowest\"\n").unwrap_err();
    for want in ["cfg.toml", "3", "edge_estimate", "lowest_pixel", "lowest_pair_midpoint", "rim_fit"] {
        assert!(e.contains(want), "{want} missing from: {e}");
    }
    // And each valid name loads.
    for name in ["lowest_pixel", "lowest_pair_midpoint", "rim_fit"] {
        parse(&format!("[landmarks]\nedge_estimate = \"{name}\"\n")).unwrap();
    }
}

#[test]
fn every_numeric_field_rejects_nan_inf_negative_and_absurd_values_with_file_line_and_field() {
    let fields = numeric_fields();
    assert!(fields.len() >= 30, "{fields:?}");
    for (section, key, integer) in fields {
        // The field on line 3, after a comment and the table header.
        let bad_values: &[&str] = if integer { &["1000000000000"] } else { &["nan", "inf", "-inf", "-1.0", "1e300"] };
        for bad in bad_values {
            let text = format!("# navigation\n[{section}]\n{key} = {bad}\n");
            let e = parse(&text).expect_err(&format!("{section}.{key} = {bad} accepted"));
            let want = format!("cfg.toml:3: {section}.{key}: ");
            assert!(e.starts_with(&want), "{section}.{key} = {bad}: {e}");
            assert!(e.contains("valid: "), "{e}");
        }
        if integer {
            // A negative count does not even deserialise: the TOML error
            // names the line and shows the key.
            let e = parse(&format!("# navigation\n[{section}]\n{key} = -1\n")).unwrap_err();
            assert!(e.starts_with("cfg.toml: ") && e.contains("line 3") && e.contains(&key), "{e}");
        }
    }
}

#[test]
fn the_four_kinds_of_bad_number_read_as_documented() {
    let cases = [
        (
            "[fit]\nmin_inlier_fraction = nan\n",
            "cfg.toml:2: fit.min_inlier_fraction: NaN is not a finite number; valid: [0, 1] (a fraction)",
        ),
        ("[gating]\nfit_max_range_m = inf\n", "cfg.toml:2: gating.fit_max_range_m: inf is not a finite number; valid: (0, 100] m"),
        (
            "\n\n[landmarks]\nmin_area_m2 = 0.5\ndeviation_threshold_m = -0.03\n",
            "cfg.toml:5: landmarks.deviation_threshold_m: -0.03 is out of range; valid: (0, 10] m",
        ),
        ("[tracking]\ngate_angle_deg = 1e300\n", "cfg.toml:2: tracking.gate_angle_deg: 1e300 is out of range; valid: (0, 180] degrees"),
        ("[fit]\nmin_points = 6\n", "cfg.toml:2: fit.min_points: 6 is out of range; valid: [7, 1e7] points (the cone has 6 parameters)"),
    ];
    for (text, want) in cases {
        assert_eq!(parse(text).unwrap_err(), want);
    }
}

#[test]
fn dotted_keys_and_inline_tables_give_the_line_too() {
    let e = parse("# a\nfit.outlier_threshold_m = nan\n").unwrap_err();
    assert!(e.starts_with("cfg.toml:2: fit.outlier_threshold_m: NaN"), "{e}");
    let e = parse("# a\n# b\ntracking = { confirm_frames = 0 }\n").unwrap_err();
    assert!(e.starts_with("cfg.toml:3: tracking.confirm_frames: 0 is out of range"), "{e}");
}

#[test]
fn a_configuration_made_in_code_is_checked_too() {
    let mut c = NavConfig::default();
    c.gating.amplitude_per_count = f64::NAN;
    assert_eq!(
        c.validate().unwrap_err().to_string(),
        "<built-in>: gating.amplitude_per_count: NaN is not a finite number; valid: (0, 1e6] camera amplitude units per count"
    );
    let e = tofpipe_core::Navigator::new(&CameraModel::centred(8, 8, 8e-3, 40e-6), c).unwrap_err();
    assert!(e.to_string().contains("gating.amplitude_per_count"), "{e}");
}

#[test]
fn the_shipped_configurations_and_the_defaults_pass() {
    NavConfig::default().validate().unwrap();
    NavConfig::counts().validate().unwrap();
    let counts = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/nav_counts.toml");
    assert_eq!(NavConfig::load(&counts).unwrap(), NavConfig::counts());
    for entry in std::fs::read_dir(counts.parent().unwrap()).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            NavConfig::load(&p).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

// dataset.json's camera.

fn dataset_text() -> String {
    let cam = CameraModel::centred(176, 144, 8e-3, 40e-6);
    let meta = DatasetMeta {
        format: FORMAT.into(),
        version: VERSION,
        scene: "test".into(),
        seed: 0,
        generator: "test".into(),
        camera: CameraInfo::from_model("ideal", &cam, 20e6),
        channels: vec!["range".into(), "amplitude".into()],
        labels: Default::default(),
        frames: vec![FrameMeta {
            index: 0,
            time_s: 0.0,
            file: "frames/000000.exr".into(),
            pose: Pose { position: [0.0; 3], rotation_xyzw: [0.0, 0.0, 0.0, 1.0] },
            truth: FrameTruth {
                run: "a".into(),
                landmarks: vec![],
                obstacles: vec![],
                pipe_axis: None,
                route_arc_m: None,
                objects: vec![],
            },
        }],
    };
    serde_json::to_string_pretty(&meta).unwrap()
}

/// Opens a dataset whose `dataset.json` is `text`; the error's text and
/// the file's path.
fn open_err(text: &str) -> (String, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dataset.json");
    std::fs::write(&path, text).unwrap();
    let e = Dataset::open(dir.path()).expect_err("opened").to_string();
    (e, path.display().to_string())
}

/// The line of `"key": value` in `text` (1-based), the first occurrence.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap_or_else(|| panic!("{needle} not in text")) + 1
}

#[test]
fn a_good_dataset_json_opens() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dataset.json"), dataset_text()).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    assert_eq!(ds.camera().width, 176);
}

#[test]
fn camera_values_out_of_range_are_named_with_line_and_field() {
    let good = dataset_text();
    let cases = [
        ("\"fx\": 200.0", "\"fx\": -200.0", "camera.fx", "-200 is out of range; valid: (0, 1e6] pixels"),
        ("\"fy\": 200.0", "\"fy\": 1e300", "camera.fy", "1e300 is out of range; valid: (0, 1e6] pixels"),
        ("\"width\": 176", "\"width\": 0", "camera.width", "0 is out of range; valid: [1, 16384] pixels"),
        ("\"height\": 144", "\"height\": 1000000", "camera.height", "1e6 is out of range; valid: [1, 16384] pixels"),
        ("\"cx\": 87.5", "\"cx\": 9000.0", "camera.cx", "9000 is out of range; valid: [-176, 352] pixels"),
        ("\"modulation_hz\": 20000000.0", "\"modulation_hz\": 0.0", "camera.modulation_hz", "0 is out of range; valid: [1000, 1e11] Hz"),
        ("\"k1\": 0.0", "\"k1\": -5e9", "camera.distortion.k1", "-5e9 is out of range; valid: [-1000, 1000]"),
    ];
    for (from, to, field, problem) in cases {
        assert!(good.contains(from), "{from}");
        let text = good.replacen(from, to, 1);
        let (e, path) = open_err(&text);
        let line = line_of(&text, to);
        assert_eq!(e.trim_end(), format!("{path}:{line}: {field}: {problem}").trim_end());
    }
}
