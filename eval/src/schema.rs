//! JSON Schema validation of the run format's files (`schemas/run/`,
//! draft 2020-12; `docs/run-format.md`).
//!
//! The schemas are built into the binary and compiled once, on first use.
//! A file that does not match its schema is reported as
//! [`EvalError::Run`] naming the file, the JSON pointer of the first wrong
//! value (`/12/landmarks/0/distance_m`), that value, what the schema wants
//! there and the field's description from the schema:
//!
//! ```text
//! RUN/detections.json: /12/landmarks/0/distance_m is "far", the schema wants
//! a number (distance_m: h of the landmark's nearest point (m): ...;
//! schemas/run/detections.schema.json#/items/properties/...)
//! ```
//!
//! `run.json` is checked for its format and version before its schema: a
//! run of another version is reported as that, not as the fields this
//! version does not know.

use crate::error::{EvalError, Result};
use crate::runformat::{RUN_FORMAT, RUN_VERSION};
use jsonschema::error::{TypeKind, ValidationErrorKind};
use jsonschema::{ValidationError, Validator};
use serde_json::Value;
use std::path::Path;
use std::sync::OnceLock;

/// A run file's schema: its file name in `schemas/run/` and its text.
struct Schema {
    file: &'static str,
    text: &'static str,
}

const RUN: Schema = Schema { file: "run.schema.json", text: include_str!("../../schemas/run/run.schema.json") };
const DETECTIONS: Schema = Schema { file: "detections.schema.json", text: include_str!("../../schemas/run/detections.schema.json") };
const TRACKS: Schema = Schema { file: "tracks.schema.json", text: include_str!("../../schemas/run/tracks.schema.json") };
const OBSTACLES: Schema = Schema { file: "obstacles.schema.json", text: include_str!("../../schemas/run/obstacles.schema.json") };
const PATHS: Schema = Schema { file: "paths.schema.json", text: include_str!("../../schemas/run/paths.schema.json") };
const LOCALISATION: Schema = Schema { file: "localisation.schema.json", text: include_str!("../../schemas/run/localisation.schema.json") };

/// The schemas, in the order of [`SCHEMAS`]'s compiled validators.
const ALL: [&Schema; 6] = [&RUN, &DETECTIONS, &TRACKS, &OBSTACLES, &PATHS, &LOCALISATION];

/// Which schema checks the run file `name` (`tracks.json` and
/// `obstacle_tracks.json` share one); `None` for a file that is no run file.
fn schema_index(name: &str) -> Option<usize> {
    Some(match name {
        "run.json" => 0,
        "detections.json" => 1,
        "tracks.json" | "obstacle_tracks.json" => 2,
        "obstacles.json" => 3,
        "paths.json" => 4,
        "localisation.json" => 5,
        _ => return None,
    })
}

/// A schema parsed and compiled.
struct Compiled {
    file: &'static str,
    schema: Value,
    validator: Validator,
}

static SCHEMAS: OnceLock<Vec<Compiled>> = OnceLock::new();

/// The compiled schemas. They are part of the program, so one that does
/// not parse or compile is a bug of this build (and the unit tests catch
/// it): a panic, not an error of the user's run.
fn compiled() -> &'static [Compiled] {
    SCHEMAS.get_or_init(|| {
        ALL.iter()
            .map(|s| {
                let schema: Value = serde_json::from_str(s.text).unwrap_or_else(|e| panic!("schemas/run/{}: not JSON: {e}", s.file));
                let validator =
                    jsonschema::draft202012::new(&schema).unwrap_or_else(|e| panic!("schemas/run/{}: not a valid schema: {e}", s.file));
                Compiled { file: s.file, schema, validator }
            })
            .collect()
    })
}

/// Checks `value`, the contents of the run file `name` read from `path`,
/// against its schema; the error names the file, the JSON path of the
/// first wrong value and what the schema wants there.
pub fn validate(path: &Path, name: &str, value: &Value) -> Result<()> {
    let Some(k) = schema_index(name) else {
        return Err(EvalError::run(
            path,
            format!("not a file of the run format {RUN_FORMAT:?} version {RUN_VERSION}: no schema for {name:?}"),
        ));
    };
    if k == 0 {
        check_version(path, value)?;
    }
    let c = &compiled()[k];
    match c.validator.validate(value) {
        Ok(()) => Ok(()),
        Err(e) => Err(EvalError::run(path, describe(&e, c))),
    }
}

/// The manifest's `format` and `version`, where they are a string and an
/// integer, must be this build's: a run of a later version may have fields
/// this version's schema would reject, and the user should learn that the
/// version is the problem.
fn check_version(path: &Path, value: &Value) -> Result<()> {
    let format = value.get("format").and_then(Value::as_str);
    let version = value.get("version").and_then(Value::as_u64);
    match (format, version) {
        (Some(f), _) if f != RUN_FORMAT => Err(EvalError::run(
            path,
            format!("format {f:?}: not a tofpipe run (this build reads format {RUN_FORMAT:?} version {RUN_VERSION}, docs/run-format.md)"),
        )),
        (_, Some(v)) if v != u64::from(RUN_VERSION) => {
            let hint = if v > u64::from(RUN_VERSION) {
                "a later version than this build knows: score it with a newer tofpipe"
            } else {
                "an earlier version"
            };
            Err(EvalError::run(
                path,
                format!(
                    "format {RUN_FORMAT:?} version {v}, {hint}; this build reads version {RUN_VERSION} only (docs/run-format.md, \"Versions\")"
                ),
            ))
        }
        _ => Ok(()),
    }
}

/// Longest value shown in an error, in characters.
const MAX_SHOWN: usize = 80;

/// `v` as compact JSON, cut to [`MAX_SHOWN`] characters.
fn show(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() <= MAX_SHOWN { s } else { format!("{}...", s.chars().take(MAX_SHOWN - 3).collect::<String>()) }
}

/// The segments of a JSON pointer, unescaped.
fn segments(pointer: &str) -> impl Iterator<Item = String> + '_ {
    pointer.split('/').skip(1).map(|s| s.replace("~1", "/").replace("~0", "~"))
}

/// The schema node at `pointer` (a keyword location: `/items/properties/x`).
fn node<'a>(schema: &'a Value, pointer: &str) -> Option<&'a Value> {
    segments(pointer).try_fold(schema, |v, seg| match v {
        Value::Object(m) => m.get(&seg),
        Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

/// The name of the field at an instance path: its last property name
/// (`distance_m` of `/12/landmarks/0/distance_m`), `None` for an array
/// element or the top level.
fn field_name(pointer: &str) -> Option<String> {
    let last = segments(pointer).last()?;
    last.parse::<usize>().is_err().then_some(last)
}

fn quoted_list(items: &[Value]) -> String {
    items.iter().map(Value::to_string).collect::<Vec<_>>().join(", ")
}

/// What the schema wants where `e` failed, in words.
fn wanted(kind: &ValidationErrorKind) -> Option<String> {
    Some(match kind {
        ValidationErrorKind::Type { kind: TypeKind::Single(t) } => format!("{} {t}", article(&t.to_string())),
        ValidationErrorKind::Type { kind: TypeKind::Multiple(ts) } => {
            let names: Vec<String> = ts.iter().map(|t| t.to_string()).collect();
            format!("one of the types {}", names.join(", "))
        }
        ValidationErrorKind::Enum { options } => match options.as_array() {
            Some(a) => format!("one of {}", quoted_list(a)),
            None => format!("one of {options}"),
        },
        ValidationErrorKind::Constant { expected_value } => expected_value.to_string(),
        ValidationErrorKind::Minimum { limit } => format!("at least {limit}"),
        ValidationErrorKind::ExclusiveMinimum { limit } => format!("more than {limit}"),
        ValidationErrorKind::Maximum { limit } => format!("at most {limit}"),
        ValidationErrorKind::ExclusiveMaximum { limit } => format!("less than {limit}"),
        ValidationErrorKind::MinItems { limit } => format!("at least {limit} item{}", if *limit == 1 { "" } else { "s" }),
        ValidationErrorKind::MaxItems { limit } => format!("at most {limit} item{}", if *limit == 1 { "" } else { "s" }),
        ValidationErrorKind::MinLength { limit } => format!("at least {limit} character{}", if *limit == 1 { "" } else { "s" }),
        _ => return None,
    })
}

/// The first sentence of a schema description, without its full stop.
fn first_sentence(d: &str) -> String {
    d.split_once(". ").map_or(d, |(first, _)| first).trim_end_matches('.').to_string()
}

fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" }
}

/// The message of a schema error: where (the JSON pointer), the value,
/// what the schema wants, the field's description and the schema
/// location.
fn describe(e: &ValidationError<'_>, c: &Compiled) -> String {
    let at = e.instance_path.as_str();
    let place = if at.is_empty() { "the top level".to_string() } else { at.to_string() };
    let keyword_at = e.schema_path.as_str();
    // The schema node holding the failed keyword: its parent location.
    let parent = keyword_at.rsplit_once('/').map_or("", |(p, _)| p);
    let parent_node = node(&c.schema, parent);
    let description = |n: Option<&Value>| n.and_then(|n| n.get("description")).and_then(Value::as_str).map(first_sentence);
    let (problem, about) = match &e.kind {
        ValidationErrorKind::Required { property } => {
            let name = property.as_str().map_or_else(|| property.to_string(), str::to_string);
            let what = parent_node.and_then(|n| n.get("properties")).and_then(|p| p.get(&name));
            (
                format!("{place} lacks the required field {property} (it holds {})", show(&e.instance)),
                description(what).map(|d| format!("{name}: {d}")),
            )
        }
        ValidationErrorKind::AdditionalProperties { unexpected } => {
            let allowed: Vec<String> = parent_node
                .and_then(|n| n.get("properties"))
                .and_then(Value::as_object)
                .map(|m| m.keys().cloned().collect())
                .unwrap_or_default();
            let list = unexpected.iter().map(|u| format!("{u:?}")).collect::<Vec<_>>().join(", ");
            (
                format!(
                    "{place} has the field{} {list}, which the schema does not allow (its fields: {})",
                    if unexpected.len() == 1 { "" } else { "s" },
                    allowed.join(", ")
                ),
                None,
            )
        }
        kind => {
            let problem = match wanted(kind) {
                Some(w) => format!("{place} is {}, the schema wants {w}", show(&e.instance)),
                None => format!("{place}: {e}"),
            };
            (
                problem,
                description(parent_node).map(|d| match field_name(at) {
                    Some(n) => format!("{n}: {d}"),
                    None => d,
                }),
            )
        }
    };
    let about = about.map(|a| format!("{a}; ")).unwrap_or_default();
    format!("{problem} ({about}schemas/run/{}#{keyword_at})", c.file)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use std::path::PathBuf;
    use tofpipe_core::config::NavConfig;
    use tofpipe_core::dataset::Dataset;

    /// Every schema parses, compiles, and has a description on every
    /// property (the documentation of the format).
    #[test]
    fn schemas_compile_and_describe_every_field() {
        assert_eq!(compiled().len(), ALL.len());
        fn walk(v: &Value, at: &str, missing: &mut Vec<String>) {
            if let Some(props) = v.get("properties").and_then(Value::as_object) {
                for (k, p) in props {
                    if p.get("description").and_then(Value::as_str).is_none_or(str::is_empty) {
                        missing.push(format!("{at}/properties/{k}"));
                    }
                    walk(p, &format!("{at}/properties/{k}"), missing);
                }
            }
            if let Some(items) = v.get("items") {
                walk(items, &format!("{at}/items"), missing);
            }
        }
        for c in compiled() {
            assert!(c.schema.get("description").is_some(), "{}", c.file);
            assert_eq!(c.schema["$schema"], "https://json-schema.org/draft/2020-12/schema", "{}", c.file);
            let mut missing = Vec::new();
            walk(&c.schema, "", &mut missing);
            assert!(missing.is_empty(), "{}: no description at {missing:?}", c.file);
        }
    }

    /// Renders the first `frames` frames of `scene` (ideal camera) into
    /// `dir`.
    fn render(scene: &str, dir: &Path, frames: usize) -> Dataset {
        let opts = tofpipe_sim::output::RenderOptions {
            scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes").join(format!("{scene}.toml")),
            out: dir.to_path_buf(),
            camera: "ideal".into(),
            sets: Vec::new(),
            frames: Some(frames),
            seed: None,
            previews: false,
            cancel: None,
        };
        tofpipe_sim::output::render_dataset(&opts, &|_, _| {}).expect("renders");
        Dataset::open(dir).expect("dataset opens")
    }

    fn read(dir: &Path, name: &str) -> Value {
        serde_json::from_slice(&std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))).expect("JSON")
    }

    fn check(name: &str, v: &Value) -> Result<()> {
        validate(&PathBuf::from("RUN").join(name), name, v)
    }

    fn error(name: &str, v: &Value) -> String {
        match check(name, v) {
            Ok(()) => panic!("{name} passed: {}", show(v)),
            Err(e) => e.to_string(),
        }
    }

    /// What the built-in navigator writes passes every schema: a T
    /// junction (landmarks, tracks, the end wall as an obstacle, paths)
    /// with its map (localisation), the obstacle scene (obstacles, ok
    /// paths), and `RunData::load` reads both.
    #[test]
    fn the_built_in_navigators_runs_pass() {
        let tmp = tempfile::tempdir().unwrap();
        for (scene, frames) in [("t_junction", 40), ("obstacle_box", 12)] {
            let data = tmp.path().join(scene);
            let ds = render(scene, &data, frames);
            let map =
                tofpipe_sim::map::scene_map(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenes/{scene}.toml"))).unwrap();
            let run = tofpipe_core::nav::navigate_with_map(&ds, &NavConfig::default(), false, Some(&map)).unwrap();
            let out = tmp.path().join(format!("{scene}_run"));
            tofpipe_core::nav::write_run(&out, &run, false).unwrap();
            crate::runformat::write_manifest(&out, &crate::runformat::RunManifest::new("tofpipe test", &ds)).unwrap();
            for (name, _) in crate::runformat::RUN_FILES {
                let v = read(&out, name);
                check(name, &v).unwrap_or_else(|e| panic!("{scene}: {e}"));
            }
            let loaded = crate::runformat::RunData::load(&out, &ds).unwrap();
            assert_eq!(loaded.detections.len(), frames);
            assert!(loaded.localisation.is_some());
            if scene == "t_junction" {
                assert!(run.detections.iter().any(|d| !d.landmarks.is_empty()), "no landmark to check");
                assert!(run.tracks.iter().any(|t| t.confirmed));
                assert!(run.detections.iter().any(|d| !d.candidates.is_empty()));
            } else {
                assert!(run.obstacles.iter().any(|o| !o.obstacles.is_empty()), "no obstacle to check");
                assert!(run.paths.iter().any(|p| !p.path_camera.is_empty()), "no path to check");
            }
        }
    }

    /// Minimal files with only the fields the scorer reads pass too.
    #[test]
    fn minimal_files_pass() {
        let ok = [
            (
                "run.json",
                json!({"format": "tofpipe-run", "version": 1, "navigator": "mine 1.0", "dataset": {"scene": "t.toml", "seed": 1, "frames": 2}}),
            ),
            (
                "detections.json",
                json!([{"index": 0, "time_s": 0.0, "landmarks": []}, {"index": 1, "time_s": 0.1, "landmarks": [{"distance_m": 1.2, "theta_rad": 0}]}]),
            ),
            (
                "tracks.json",
                json!([{"track_id": 0, "confirmed": false, "frames": [{"index": 1, "time_s": 0.1, "distance_m": 1.2, "theta_rad": 0.0}]}]),
            ),
            ("obstacle_tracks.json", json!([])),
            (
                "obstacles.json",
                json!([{"index": 0, "time_s": 0.0, "obstacles": [{"distance_m": 1.0, "x_m": 0, "y_m": 0, "width_m": 0.1, "height_m": 0.1}]}]),
            ),
            (
                "paths.json",
                json!([{"index": 0, "status": "no_view"}, {"index": 1, "status": "ok", "path_camera": [[0.0, 0.1, 0.0], [0.0, 0.1, 0.1]]}]),
            ),
            ("localisation.json", json!([{"index": 0, "time_s": 0.0, "arc_m": 1.5, "std_m": null, "run": null}])),
        ];
        for (name, v) in ok {
            check(name, &v).unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn a_missing_required_field_is_named_with_its_place() {
        let det = json!([{"index": 0, "time_s": 0.0, "landmarks": []}, {"index": 1, "time_s": 0.1, "landmarks": [{"theta_rad": 0.0}]}]);
        let e = error("detections.json", &det);
        assert!(e.starts_with("RUN/detections.json: /1/landmarks/0 lacks the required field \"distance_m\""), "{e}");
        assert!(e.contains("distance_m: h of the landmark's nearest point (m)"), "{e}");
        assert!(e.contains("schemas/run/detections.schema.json#/items/properties/landmarks/items/required"), "{e}");
        let e = error("tracks.json", &json!([{"track_id": 0, "frames": []}]));
        assert!(e.contains("/0 lacks the required field \"confirmed\""), "{e}");
        let e = error("localisation.json", &json!([{"index": 0, "arc_m": 1.0}]));
        assert!(e.contains("/0 lacks the required field \"time_s\""), "{e}");
        let e =
            error("run.json", &json!({"format": "tofpipe-run", "version": 1, "navigator": "x", "dataset": {"scene": "s", "frames": 2}}));
        assert!(e.contains("/dataset lacks the required field \"seed\""), "{e}");
    }

    #[test]
    fn a_wrong_type_gives_the_pointer_the_value_and_the_type() {
        let mut det = Vec::new();
        for i in 0..14 {
            det.push(json!({"index": i, "time_s": 0.1 * i as f64, "landmarks": [{"distance_m": 1.0, "theta_rad": 0.0}]}));
        }
        det[12]["landmarks"][0]["distance_m"] = json!("far");
        let e = error("detections.json", &Value::Array(det));
        assert!(e.starts_with("RUN/detections.json: /12/landmarks/0/distance_m is \"far\", the schema wants a number"), "{e}");
        assert!(e.contains("(distance_m: h of the landmark"), "{e}");
        // A negative or fractional index, a null where no null is allowed.
        let e = error("tracks.json", &json!([{"track_id": -1, "confirmed": true, "frames": []}]));
        assert!(e.contains("/0/track_id is -1, the schema wants at least 0"), "{e}");
        let e = error("obstacles.json", &json!([{"index": 0.5, "time_s": 0.0, "obstacles": []}]));
        assert!(e.contains("/0/index is 0.5, the schema wants an integer"), "{e}");
        let e = error("detections.json", &json!({"frames": []}));
        assert!(e.contains("the top level is {\"frames\":[]}, the schema wants an array"), "{e}");
        let e = error(
            "tracks.json",
            &json!([{"track_id": 0, "confirmed": true, "frames": [{"index": 0, "time_s": null, "distance_m": 1, "theta_rad": 0}]}]),
        );
        assert!(e.contains("/0/frames/0/time_s is null, the schema wants a number"), "{e}");
        let e = error("paths.json", &json!([{"index": 0, "status": "ok", "path_camera": [[0.0, 0.1]]}]));
        assert!(e.contains("/0/path_camera/0 is [0.0,0.1], the schema wants at least 3 items"), "{e}");
        // Long values are cut.
        let e = error("detections.json", &json!([{"index": 0, "time_s": 0.0, "landmarks": "x".repeat(500)}]));
        assert!(e.contains("xxx..., the schema wants an array") && e.len() < 500, "{e}");
    }

    #[test]
    fn a_bad_status_lists_the_valid_ones() {
        let e = error("paths.json", &json!([{"index": 0, "status": "ok"}, {"index": 1, "status": "clear"}]));
        assert!(e.starts_with("RUN/paths.json: /1/status is \"clear\", the schema wants one of \"ok\", \"blocked\", \"no_view\""), "{e}");
        assert!(e.contains("status: \"ok\": a path was planned"), "{e}");
        let e = error("tracks.json", &json!([{"track_id": 0, "side": "up", "confirmed": true, "frames": []}]));
        assert!(e.contains("/0/side is \"up\", the schema wants one of \"left\", \"right\", \"top\", \"bottom\", null"), "{e}");
    }

    #[test]
    fn the_manifest_is_strict_and_versioned() {
        let base = json!({"format": "tofpipe-run", "version": 1, "navigator": "x", "dataset": {"scene": "s", "seed": 0, "frames": 2}});
        let mut extra = base.clone();
        extra["dataset"]["camera"] = json!("ideal");
        let e = error("run.json", &extra);
        assert!(e.contains("/dataset has the field \"camera\", which the schema does not allow (its fields: frames, scene, seed)"), "{e}");
        let mut future = base.clone();
        future["version"] = json!(2);
        future["producer"] = json!({"name": "x"});
        let e = error("run.json", &future);
        assert!(e.contains("version 2, a later version than this build knows") && e.contains("reads version 1 only"), "{e}");
        let mut other = base.clone();
        other["format"] = json!("tofpipe-dataset");
        let e = error("run.json", &other);
        assert!(e.contains("format \"tofpipe-dataset\": not a tofpipe run"), "{e}");
        let mut bad = base;
        bad["version"] = json!("1");
        let e = error("run.json", &bad);
        assert!(e.contains("/version is \"1\", the schema wants 1"), "{e}");
        let e = error("notes.json", &json!({}));
        assert!(e.contains("no schema for \"notes.json\""), "{e}");
    }
}
