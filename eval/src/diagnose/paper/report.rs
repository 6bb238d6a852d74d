//! The files of `diagnose --paper`: `paper.md` (the tables), `profile.toml`
//! (the starting profile with the fitted parameters) and `paper.json`
//! (everything, written last).

use super::observations::{OBSERVATIONS, fmt};
use super::{PaperDiagnosis, fit};
use crate::error::{EvalError, Result};
use std::fmt::Write as _;
use std::path::Path;
use tofpipe_core::fsutil::{write_atomic, write_json_atomic};
use tofpipe_sim::profile::CameraProfile;

fn cell(v: Option<f64>) -> String {
    v.map_or("-".into(), fmt)
}

fn yes(b: Option<bool>) -> &'static str {
    match b {
        Some(true) => "yes",
        Some(false) => "no",
        None => "-",
    }
}

/// `paper.md`.
pub fn markdown(d: &PaperDiagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# The pipe-navigation paper's observations, simulated with `{}`\n", d.camera);
    if !d.sets.is_empty() {
        let _ = writeln!(s, "Starting profile overrides: `{}`.\n", d.sets.join("` `"));
    }
    let _ = writeln!(
        s,
        "Each observation is computed from simulated runs as the paper computed it from its camera's (\"how\" below). \
         \"cause\" is the defect whose removal moves the value most.\n"
    );
    let _ = writeln!(s, "| observation | measured | defaults | fitted | reproduced, defaults / fitted | cause |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for o in &d.observations {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} / {} | {} |",
            o.what,
            o.measured.describe(&o.unit),
            cell(o.values.get("defaults").copied().flatten()),
            cell(o.values.get("fitted").copied().flatten()),
            yes(o.reproduced_by_defaults),
            yes(o.reproduced_by_fitted),
            o.cause.as_deref().unwrap_or("-"),
        );
    }
    let _ = writeln!(s, "\n## Each defect off in turn\n");
    let offs: Vec<_> = d.variants.iter().filter(|v| v.key.starts_with("no_")).collect();
    let _ = write!(s, "| observation | defaults |");
    for v in &offs {
        let _ = write!(s, " {} |", v.label);
    }
    let _ = write!(s, "\n|---|---|");
    for _ in &offs {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
    for o in &d.observations {
        let _ = write!(s, "| {} ({}) | {} |", o.key, o.unit, cell(o.values.get("defaults").copied().flatten()));
        for v in &offs {
            let _ = write!(s, " {} |", cell(o.values.get(&v.key).copied().flatten()));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "\n## The fit\n");
    let _ = writeln!(
        s,
        "A full grid over the free parameters, on the straight pipe's observations ({}); cost = the sum of \
         ((simulated - measured) / (20 % of measured))^2 (a sign: 0 when reproduced), plus {} x ((p - start) / grid span)^2 \
         per parameter. Cost at the start {}, fitted {}.\n",
        d.fit.observations.join(", "),
        d.fit.pull,
        fmt(d.fit.cost_start),
        fmt(d.fit.cost_fitted)
    );
    let _ = writeln!(s, "| parameter | start | fitted | grid | why free |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for p in &d.fit.params {
        let grid: Vec<String> = p.grid.iter().map(|v| fmt(*v)).collect();
        let _ = writeln!(s, "| `{}` | {} | {} | {} | {} |", p.key, fmt(p.start), fmt(p.fitted), grid.join(", "), p.why);
    }
    let _ = writeln!(s, "\n### Each parameter swept, the others at their start\n");
    let start: Vec<f64> = d.fit.params.iter().zip(fit::FREE.iter()).map(|(p, f)| fit::nearest(f, p.start)).collect();
    let _ = write!(s, "| parameter | value |");
    for k in &d.fit.observations {
        let _ = write!(s, " {k} |");
    }
    let _ = write!(s, "\n|---|---|");
    for _ in &d.fit.observations {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
    for (j, p) in d.fit.params.iter().enumerate() {
        for g in d.fit.grid.iter().filter(|g| g.params.iter().enumerate().all(|(i, &v)| i == j || v == start[i])) {
            let _ = write!(s, "| `{}` | {} |", p.key, fmt(g.params[j]));
            for v in &g.values {
                let _ = write!(s, " {} |", cell(*v));
            }
            let _ = writeln!(s);
        }
    }
    let _ = writeln!(s, "\n## How each value is computed\n");
    for o in &d.observations {
        let _ = writeln!(s, "- `{}`: {}. The paper: {}.", o.key, o.how, o.source);
        for (k, n) in &o.notes {
            let _ = writeln!(s, "  - {k}: no value: {n}");
        }
    }
    debug_assert!(d.observations.iter().all(|o| OBSERVATIONS.iter().any(|p| p.key == o.key)));
    s
}

/// The starting profile with the fitted parameters set.
pub fn profile_text(d: &PaperDiagnosis, start: &CameraProfile, fitted_sets: &[String]) -> Result<String> {
    let mut table = toml::Table::try_from(start).map_err(|e| EvalError::input("profile.toml", e.to_string()))?;
    for s in fitted_sets {
        tofpipe_sim::profile::apply_override(&mut table, s)?;
    }
    table.insert("name".into(), toml::Value::String(format!("{}-paper-fit", start.name)));
    table.insert(
        "description".into(),
        toml::Value::String(format!("{} with its free parameters fitted to the pipe-navigation paper's straight pipe", start.name)),
    );
    let body = toml::to_string(&table).map_err(|e| EvalError::input("profile.toml", e.to_string()))?;
    let mut head = String::new();
    let _ = writeln!(head, "# Written by tofpipe diagnose --paper pipe-navigation: the profile {} with", d.camera);
    let _ = writeln!(head, "# {}", fitted_sets.join(" "));
    let text = format!("{head}\n{body}");
    CameraProfile::parse(&text, Path::new("profile.toml"), &[])?;
    Ok(text)
}

/// Writes `paper.md`, `profile.toml` and, last, `paper.json`.
pub fn write(dir: &Path, d: &PaperDiagnosis, start: &CameraProfile, fitted_sets: &[String]) -> Result<()> {
    write_atomic(&dir.join("paper.md"), markdown(d).as_bytes())?;
    write_atomic(&dir.join("profile.toml"), profile_text(d, start, fitted_sets)?.as_bytes())?;
    write_json_atomic(&dir.join("paper.json"), d)?;
    Ok(())
}

/// The line the command prints.
pub fn summary(d: &PaperDiagnosis, dir: &Path) -> String {
    let mut s = String::new();
    for o in &d.observations {
        let _ = writeln!(
            s,
            "{}: measured {}, defaults {}, fitted {} (cause: {})",
            o.key,
            o.measured.describe(&o.unit),
            cell(o.values.get("defaults").copied().flatten()),
            cell(o.values.get("fitted").copied().flatten()),
            o.cause.as_deref().unwrap_or("-")
        );
    }
    let _ = write!(s, "wrote {0}/paper.json, {0}/paper.md, {0}/profile.toml", dir.display());
    s
}
