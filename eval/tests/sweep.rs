//! `tofpipe sweep` as a user runs it: the grid's order, bad input refused
//! before anything is written, resuming after an interruption or damage,
//! shards merged into the unsharded sweep's table, merges that refuse a
//! missing or duplicated point, the Slurm array script.
//!
//! Every sweep here renders a frame or two of scenes/t_junction.toml with
//! the `ideal` camera: the physics does not matter, the bookkeeping does.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tofpipe_eval::sweep::grid::{Grid, Param};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scene() -> String {
    root().join("scenes/t_junction.toml").display().to_string()
}

/// `tofpipe sweep ARGS` without the shard variables of a cluster the
/// tests may run in.
fn sweep(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tofpipe"));
    c.arg("sweep").args(args);
    for v in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_MAX", "JOB_COMPLETION_INDEX"] {
        c.env_remove(v);
    }
    c
}

/// The 2 x 2 grid most tests sweep, one frame a point, into `out`.
fn small(out: &Path, extra: &[&str]) -> Command {
    let mut c = sweep(&[
        "--scene",
        &scene(),
        "--camera",
        "ideal",
        "--frames",
        "1",
        "--param",
        "scene.defaults.albedo=0.3,0.6",
        "--param",
        "sensor.psf.enabled=false,true",
        "--out",
    ]);
    c.arg(out).args(extra);
    c
}

fn ok(mut c: Command) -> Output {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{:?} failed:\n{}\n{}", c, String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    o
}

fn fails(mut c: Command) -> String {
    let o = c.output().unwrap();
    assert!(!o.status.success(), "{c:?} should fail:\n{}", String::from_utf8_lossy(&o.stdout));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn csv(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("sweep.csv")).unwrap()
}

fn point(dir: &Path, k: usize) -> PathBuf {
    dir.join("points").join(format!("{k:06}"))
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn grid_parsing_and_point_order() {
    let g = Grid::parse(&["a=1,2".into(), "scene.b = x, y ,z".into()]).unwrap();
    assert_eq!(g.len(), 6);
    assert_eq!(g.shape(), "2 x 3");
    // The first --param varies slowest.
    let order: Vec<Vec<&str>> = (0..6).map(|k| g.values(k)).collect();
    assert_eq!(order, [["1", "x"], ["1", "y"], ["1", "z"], ["2", "x"], ["2", "y"], ["2", "z"]]);
    for k in 0..6 {
        assert_eq!(g.index_of(&g.indices(k)), k);
    }
    let base = tofpipe_eval::pipeline::Scenario::default();
    let s = g.scenario(&base, 4);
    assert_eq!((s.sets, s.scene_sets), (vec!["a=2".to_string()], vec!["b=y".to_string()]));
    // Commas inside brackets and quotes do not split.
    let p = Param::parse(r#"k=[1,2],"a,b",3"#).unwrap();
    assert_eq!(p.values, ["[1,2]", "\"a,b\"", "3"]);
    assert_eq!(Param::parse("k=0.5").unwrap().numeric(), Some(vec![0.5]));
    assert_eq!(Param::parse("k=false,true").unwrap().numeric(), None);
    for bad in ["k", "=1", "k=", "k=1,,2", "k=1,", "k=1,1", "a..b=1", "scene.=1", "k=[1,2", "k=\"a"] {
        let e = Param::parse(bad).unwrap_err().to_string();
        assert!(e.starts_with(&format!("--param {bad}:")), "{bad}: {e}");
    }
    let e = Grid::parse(&["a=1".into(), "a=2".into()]).unwrap_err().to_string();
    assert!(e.contains("already swept"), "{e}");
    let huge: Vec<String> = (0..6).map(|i| format!("k{i}=1,2,3,4,5,6,7,8,9,10")).collect();
    assert!(Grid::parse(&huge).unwrap_err().to_string().contains("more than"));
}

#[test]
fn sweep_writes_a_row_per_point_and_the_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sw");
    let o = ok(small(&out, &[]));
    assert!(stdout(&o).contains("4 run now"), "{}", stdout(&o));
    let text = csv(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "{text}");
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(header[..3], ["point", "scene.defaults.albedo", "sensor.psf.enabled"]);
    let metrics = &header[3..];
    assert!(!metrics.is_empty() && metrics.windows(2).all(|w| w[0] < w[1]), "metrics sorted: {metrics:?}");
    assert!(metrics.contains(&"paths.ok_rate"), "{metrics:?}");
    let firsts: Vec<String> = lines[1..].iter().map(|l| l.split(',').take(3).collect::<Vec<_>>().join(",")).collect();
    assert_eq!(firsts, ["0,0.3,false", "1,0.3,true", "2,0.6,false", "3,0.6,true"]);
    for k in 0..4 {
        let p = point(&out, k);
        for f in ["result.toml", "score.json", "score.md", "data/dataset.json", "data/scene.toml", "run/run.json"] {
            assert!(p.join(f).is_file(), "point {k}: {f} missing");
        }
        assert!(!p.join("data/frames").exists(), "frames kept without --keep-data");
    }
    // The point's overrides reached its scene and its camera.
    let scene2: toml::Table = std::fs::read_to_string(point(&out, 2).join("data/scene.toml")).unwrap().parse().unwrap();
    assert_eq!(scene2["defaults"]["albedo"].as_float(), Some(0.6));
    let ds: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(point(&out, 1).join("data/dataset.json")).unwrap()).unwrap();
    assert!(ds.to_string().contains(r#""psf":{"core""#) && ds.to_string().contains(r#""enabled":true"#));
    // A PNG of each metric against each parameter.
    for key in ["scene.defaults.albedo", "sensor.psf.enabled"] {
        let pngs = entries(&out.join("plots").join(key));
        assert_eq!(pngs.len(), metrics.len(), "{key}: {pngs:?}");
        let png = std::fs::read(out.join("plots").join(key).join("paths.ok_rate.png")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(!pngs.iter().any(|n| n.contains(".tmp")), "{pngs:?}");
    }
    // Without a terminal there is no progress bar, only a line a point.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("[==") && !err.contains('\r'), "{err}");
    assert_eq!(err.matches("sweep: point").count(), 4, "{err}");
}

#[test]
fn bad_input_is_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sw");
    let base = |params: &[&str], extra: &[&str]| {
        let mut c = sweep(&["--scene", &scene(), "--camera", "sr3000"]);
        for p in params {
            c.args(["--param", p]);
        }
        c.arg("--out").arg(&out).args(extra);
        c
    };
    let cases: &[(&str, &str)] = &[
        // An unknown profile key, an unknown scene key.
        ("sensor.psf.nonsense=1", "unknown field `nonsense`"),
        ("scene.defaults.colour=1", "unknown field `colour`"),
        // A value of the wrong type, in the second value.
        ("sensor.multipath.bounces=1,two", "holds a integer, not a string"),
        ("sensor.multipath.bounces=1.5", "holds a integer, not a float"),
        ("scene.defaults.albedo=0.5,red", "holds a float, not a string"),
        ("sensor.psf.enabled=true,yes", "holds a boolean, not a string"),
        // Out of range.
        ("sensor.psf.tail.weight=0.01,1.5", "out of range"),
        // Malformed.
        ("sensor.psf.tail.weight", "no `=`"),
        ("=1,2", "key before `=` is empty"),
        ("sensor.psf.tail.weight=", "no values"),
        ("sensor.psf.tail.weight=0.1,,0.2", "empty"),
        ("sensor.psf.tail.weight=0.1,0.1", "given twice"),
        ("sensor psf=1", "is not a key"),
    ];
    for (p, needle) in cases {
        let err = fails(base(&["scene.defaults.diameter_m=0.3,0.4", p], &[]));
        assert!(err.starts_with(&format!("error: --param {p}")), "{p}: {err}");
        assert!(err.contains(needle), "{p}: {needle:?} missing from {err}");
        assert!(!out.exists(), "{p}: output written");
    }
    // Each error names its --param as given.
    let err = fails(base(&["sensor.psf.nonsense=1"], &[]));
    assert!(err.starts_with("error: --param sensor.psf.nonsense=1:"), "{err}");
    for (extra, needle) in [
        (&["--frames", "100000"][..], "the trajectory has only"),
        (&["--navigator", "my_nav {data}"][..], "has no {run}"),
        (&["--shard", "2/2"][..], "must be below"),
        (&["--shard", "1"][..], "expected I/N"),
        (&["--jobs", "0"][..], "jobs"),
    ] {
        let err = fails(base(&["scene.defaults.albedo=0.3"], extra));
        assert!(err.contains(needle), "{extra:?}: {needle:?} missing from {err}");
        assert!(!out.exists(), "{extra:?}: output written");
    }
    let mut c = sweep(&["--scene", "no/such.toml", "--param", "sensor.psf.enabled=true", "--out"]);
    c.arg(&out);
    let err = fails(c);
    assert!(err.contains("no/such.toml"), "{err}");
    let mut c = sweep(&["--scene", &scene(), "--camera", "nope", "--param", "sensor.psf.enabled=true", "--out"]);
    c.arg(&out);
    let err = fails(c);
    assert!(err.contains("unknown camera profile `nope`"), "{err}");
    assert!(!out.exists());
    // A folder that is not a sweep's is not written into.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let err = fails(base(&["scene.defaults.albedo=0.3"], &[]));
    assert!(err.contains("not a sweep folder") && err.contains("notes.txt"), "{err}");
    assert_eq!(entries(&out), ["notes.txt"]);
    assert_eq!(entries(tmp.path()), ["sw"]);
}

#[test]
fn rerun_redoes_only_incomplete_points_and_refuses_another_grid() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sw");
    ok(small(&out, &["--no-plots", "--keep-data"]));
    let first = csv(&out);
    assert!(point(&out, 0).join("data/frames/000000.exr").is_file(), "--keep-data keeps the frames");
    // Complete points are kept as they are: a marker in them survives.
    for k in [0, 3] {
        std::fs::write(point(&out, k).join("marker"), "kept").unwrap();
    }
    // Point 1 lost its result file; point 2 is half a folder (as if killed
    // while navigating).
    std::fs::remove_file(point(&out, 1).join("result.toml")).unwrap();
    std::fs::write(point(&out, 1).join("marker"), "stale").unwrap();
    std::fs::remove_file(point(&out, 2).join("result.toml")).unwrap();
    std::fs::remove_dir_all(point(&out, 2).join("run")).unwrap();
    std::fs::remove_file(point(&out, 2).join("score.json")).unwrap();
    let o = ok(small(&out, &["--no-plots", "--keep-data"]));
    let s = stdout(&o);
    assert!(s.contains("2 run now") && s.contains("2 complete before"), "{s}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("point 1 done") && err.contains("point 2 done") && !err.contains("point 0 done"), "{err}");
    for k in [0, 3] {
        assert!(point(&out, k).join("marker").is_file(), "point {k} was redone");
    }
    assert!(!point(&out, 1).join("marker").exists(), "point 1 was not redone from scratch");
    assert!(point(&out, 2).join("run/run.json").is_file() && point(&out, 2).join("score.json").is_file());
    assert_eq!(csv(&out), first, "the table differs after resuming");
    // Nothing left to do.
    let s = stdout(&ok(small(&out, &["--no-plots"])));
    assert!(s.contains("0 run now") && s.contains("4 complete before"), "{s}");
    // Another grid into the same folder is refused, the folder untouched.
    let mut other =
        sweep(&["--scene", &scene(), "--camera", "ideal", "--frames", "1", "--param", "scene.defaults.albedo=0.3,0.5", "--out"]);
    other.arg(&out);
    let err = fails(other);
    assert!(err.contains("another grid") && err.contains("scene.defaults.albedo=0.3,0.5"), "{err}");
    let err = fails(small(&out, &["--seed", "7"]));
    assert!(err.contains("--seed: not given in the folder, 7 in this run"), "{err}");
    let err = fails(small(&out, &["--shard", "0/2"]));
    assert!(err.contains("holds the whole grid") && err.contains("shard 0/2"), "{err}");
    assert_eq!(csv(&out), first);
    assert_eq!(entries(&out), [".sweep.lock", "points", "sweep.csv", "sweep.json"]);
}

#[test]
fn interrupted_sweep_resumes_where_it_stopped() {
    let tmp = tempfile::tempdir().unwrap();
    let grid = |out: &Path| {
        let mut c = sweep(&[
            "--scene",
            &scene(),
            "--camera",
            "ideal",
            "--frames",
            "2",
            "--no-plots",
            "--param",
            "scene.defaults.albedo=0.3,0.45,0.6",
        ]);
        c.arg("--out").arg(out);
        c
    };
    let reference = tmp.path().join("ref");
    ok(grid(&reference));
    let out = tmp.path().join("sw");
    let child = grid(&out).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let t0 = std::time::Instant::now();
    let wait_for = |p: PathBuf| {
        while !p.exists() {
            assert!(t0.elapsed().as_secs() < 120, "{} did not appear", p.display());
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    };
    // A second sweep into the folder is kept out while the first runs.
    wait_for(out.join("sweep.json"));
    let err = fails(grid(&out));
    assert!(err.contains("another tofpipe sweep is running"), "{err}");
    // Interrupted once the first point is complete.
    wait_for(point(&out, 0).join("result.toml"));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("rerun the same command to resume"), "{err}");
    assert!(!out.join("sweep.csv").exists(), "a table of an unfinished sweep");
    let done = (0..3).filter(|&k| point(&out, k).join("result.toml").exists()).count();
    assert!((1..3).contains(&done), "{done} points complete");
    let s = stdout(&ok(grid(&out)));
    assert!(s.contains(&format!("{} run now", 3 - done)), "{s}");
    assert_eq!(csv(&out), csv(&reference));
}

#[test]
fn shards_merge_into_the_unsharded_table_and_merge_checks_its_parts() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let whole = t.join("whole");
    ok(small(&whole, &[]));
    // Shard 0 of 2 from Slurm's variables, shard 1 from a Kubernetes index.
    let mut s0 = small(&t.join("s0"), &["--no-plots"]);
    s0.env("SLURM_ARRAY_TASK_ID", "0").env("SLURM_ARRAY_TASK_COUNT", "2");
    let o = ok(s0);
    assert!(stdout(&o).contains("shard 0/2: 2 of the grid's 4 points"), "{}", stdout(&o));
    let mut s1 = small(&t.join("s1"), &["--shard-count", "2", "--no-plots"]);
    s1.env("JOB_COMPLETION_INDEX", "1");
    ok(s1);
    assert_eq!(entries(&t.join("s0/points")), ["000000", "000002"]);
    assert_eq!(entries(&t.join("s1/points")), ["000001", "000003"]);
    let merge = |parts: &[&str], out: &str| {
        let mut c = sweep(&["merge"]);
        for p in parts {
            c.arg(t.join(p));
        }
        c.arg("--out").arg(t.join(out));
        c
    };
    let o = ok(merge(&["s1", "s0"], "merged"));
    assert!(stdout(&o).contains("merged 2 parts"), "{}", stdout(&o));
    assert_eq!(csv(&t.join("merged")), csv(&whole), "merged shards differ from the unsharded sweep");
    let plot = "plots/sensor.psf.enabled/paths.ok_rate.png";
    assert_eq!(std::fs::read(t.join("merged").join(plot)).unwrap(), std::fs::read(whole.join(plot)).unwrap());
    // Merging again into the merge's folder replaces it.
    let mut again = merge(&["s0", "s1"], "merged");
    again.arg("--no-plots");
    ok(again);

    // A missing shard: the error names the points and their shard.
    let err = fails(merge(&["s0"], "m1"));
    assert!(err.contains("2 of the grid's 4 points are missing"), "{err}");
    assert!(err.contains("point 1 (scene.defaults.albedo=0.3, sensor.psf.enabled=true): of shard 1/2"), "{err}");
    // An incomplete point of a part given: rerun that part.
    std::fs::remove_file(point(&t.join("s1"), 3).join("result.toml")).unwrap();
    let err = fails(merge(&["s0", "s1"], "m1"));
    assert!(err.contains("point 3") && err.contains("not complete in") && err.contains("s1"), "{err}");
    ok(small(&t.join("s1"), &["--shard", "1/2", "--no-plots"]));
    // A point twice: a shard run twice, or the unsharded sweep with a shard.
    let dup = t.join("s1-again");
    copy_dir(&t.join("s1"), &dup);
    let err = fails(merge(&["s0", "s1", "s1-again"], "m1"));
    assert!(err.contains("point 1 (scene.defaults.albedo=0.3, sensor.psf.enabled=true) is in both"), "{err}");
    let err = fails(merge(&["whole", "s0"], "m1"));
    assert!(err.contains("is in both"), "{err}");
    let err = fails(merge(&["s0", "s0"], "m1"));
    assert!(err.contains("given twice"), "{err}");
    // A part of another grid.
    let mut other =
        sweep(&["--scene", &scene(), "--camera", "ideal", "--frames", "1", "--no-plots", "--param", "scene.defaults.albedo=0.3"]);
    other.arg("--out").arg(t.join("other"));
    ok(other);
    let err = fails(merge(&["s0", "other"], "m1"));
    assert!(err.contains("is of another grid") && err.contains("parameters:"), "{err}");
    let err = fails(merge(&["s0", "merged"], "m1"));
    assert!(err.contains("is a merged sweep"), "{err}");
    // Nothing was written by the refused merges, nor into a run's folder.
    assert!(!t.join("m1").exists());
    let err = fails(merge(&["s0", "s1"], "whole"));
    assert!(err.contains("points were run in"), "{err}");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn emitted_slurm_array_script_runs_the_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let args = ["--scene", &scene(), "--frames", "1", "--no-plots", "--param", "scene.defaults.albedo=0.3,0.45,0.6"];
    let script = t.join("sweep.sbatch");
    let cluster = t.join("cluster");
    let mut emit = sweep(&args);
    emit.arg("--emit-sbatch").arg(&script).args(["--shard-count", "2", "--out"]).arg(&cluster);
    let o = ok(emit);
    assert!(stdout(&o).contains("sbatch --wait"), "{}", stdout(&o));
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.starts_with("#!/bin/bash\n"), "{text}");
    assert!(text.contains("#SBATCH --array=0-1\n"), "{text}");
    assert!(text.contains("--shard \"$task/2\""), "{text}");
    assert!(text.contains("sweep merge"), "{text}");
    assert!(!cluster.join("sweep.json").exists(), "--emit-sbatch runs nothing");
    // Run the tasks as Slurm would (the variables set, one after another).
    for i in 0..2 {
        let o = Command::new("bash").arg(&script).env("SLURM_ARRAY_TASK_ID", i.to_string()).output().unwrap();
        assert!(o.status.success(), "task {i}: {}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(entries(&cluster.join("shard-0/points")), ["000000", "000002"]);
    let mut merge = sweep(&["merge"]);
    merge.arg(cluster.join("shard-0")).arg(cluster.join("shard-1")).arg("--no-plots").arg("--out").arg(&cluster);
    ok(merge);
    let whole = t.join("whole");
    let mut one = sweep(&args);
    one.arg("--out").arg(&whole);
    ok(one);
    assert_eq!(csv(&cluster), csv(&whole));
    // Run outside an array job, the script says what it needs.
    let o = Command::new("bash").arg(&script).env_remove("SLURM_ARRAY_TASK_ID").output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("submit this file with sbatch"));
}

#[test]
fn external_navigator_and_map() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let one = |out: &Path, extra: &[&str]| {
        let mut c =
            sweep(&["--scene", &scene(), "--camera", "ideal", "--frames", "2", "--no-plots", "--param", "scene.defaults.albedo=0.5"]);
        c.arg("--out").arg(out).args(extra);
        c
    };
    // The built-in navigator run as an external command scores the same.
    let nav = format!("{} navigate --data {{data}} --out {{run}}", env!("CARGO_BIN_EXE_tofpipe"));
    ok(one(&t.join("ext"), &["--navigator", &nav]));
    ok(one(&t.join("builtin"), &[]));
    assert_eq!(csv(&t.join("ext")), csv(&t.join("builtin")));
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(t.join("ext/sweep.json")).unwrap()).unwrap();
    assert_eq!(m["grid"]["navigator"], nav.as_str());
    // A failing navigator stops the sweep with its error; nothing is complete.
    let err = fails(one(&t.join("broken"), &["--navigator", "echo no luck >&2; exit 3 # {data} {run}"]));
    assert!(err.contains("sweep point 0 (scene.defaults.albedo=0.5)") && err.contains("no luck"), "{err}");
    assert!(!point(&t.join("broken"), 0).join("result.toml").exists() && !t.join("broken/sweep.csv").exists());
    // --map localises along the route: its metrics join the table.
    ok(one(&t.join("map"), &["--map"]));
    let header = csv(&t.join("map")).lines().next().unwrap().to_string();
    assert!(header.contains(",localisation."), "{header}");
    assert!(point(&t.join("map"), 0).join("map.toml").is_file());
}
