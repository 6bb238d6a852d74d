//! The grid of a sweep: `--param KEY=V1,V2,...` options and the Cartesian
//! product of their values.
//!
//! Point order: the points are numbered like nested loops written in the
//! order of the `--param` options, the first one outermost. With
//! `--param a=1,2 --param b=x,y,z` the points are
//!
//! ```text
//! 0: a=1 b=x   1: a=1 b=y   2: a=1 b=z
//! 3: a=2 b=x   4: a=2 b=y   5: a=2 b=z
//! ```
//!
//! so point `k`'s value of parameter `i` is `(k / stride_i) % n_i`, where
//! `stride_i` is the product of the value counts of the parameters after
//! `i`. Keys starting with `scene.` override the scene file (without the
//! prefix, as [`crate::pipeline::Scenario::scene_sets`]); every other key
//! overrides the camera profile (as `render --set`). A parameter with one
//! value is a fixed override.

use crate::error::{EvalError, Result};
use crate::pipeline::Scenario;

/// Most points a grid may have.
pub const MAX_POINTS: usize = 100_000;

/// The prefix of scene keys.
pub const SCENE_PREFIX: &str = "scene.";

/// One `--param KEY=V1,V2,...`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Param {
    pub key: String,
    pub values: Vec<String>,
}

impl Param {
    /// Parses `KEY=V1,V2,...`. Values are split at commas outside brackets
    /// and quotes, so `k=[1,2],[3,4]` has two values; each is trimmed.
    pub fn parse(arg: &str) -> Result<Param> {
        let bad = |m: String| EvalError::input(format!("--param {arg}"), m);
        let (key, rest) = arg.split_once('=').ok_or_else(|| bad("expected KEY=V1,V2,... (no `=`)".into()))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(bad("the key before `=` is empty".into()));
        }
        let key_ok = key.split('.').all(|part| !part.is_empty() && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'));
        if !key_ok {
            return Err(bad(format!(
                "`{key}` is not a key: give dotted names of letters, digits, `_` and `-`, e.g. sensor.psf.tail.weight or scene.defaults.albedo"
            )));
        }
        if key == "scene" || key.strip_prefix(SCENE_PREFIX).is_some_and(str::is_empty) {
            return Err(bad("a scene key needs a name after `scene.`, e.g. scene.defaults.albedo".into()));
        }
        let values = split_values(rest).map_err(bad)?;
        if values.is_empty() {
            return Err(bad("no values after `=`: give one or more, separated by commas".into()));
        }
        for (i, v) in values.iter().enumerate() {
            if v.is_empty() {
                return Err(bad(format!("value {} is empty (two commas in a row, or a comma at an end)", i + 1)));
            }
            if values[..i].contains(v) {
                return Err(bad(format!("value `{v}` is given twice")));
            }
        }
        Ok(Param { key: key.to_string(), values })
    }

    /// Whether the key overrides the scene (`scene.` prefix).
    pub fn is_scene(&self) -> bool {
        self.key.starts_with(SCENE_PREFIX)
    }

    /// The option as it was given (normalised): `KEY=V1,V2`.
    pub fn display(&self) -> String {
        format!("{}={}", self.key, self.values.join(","))
    }

    /// The override of value `v`: `KEY=VALUE`, a scene key without its
    /// prefix.
    pub fn assignment(&self, v: usize) -> String {
        let key = self.key.strip_prefix(SCENE_PREFIX).unwrap_or(&self.key);
        format!("{key}={}", self.values[v])
    }

    /// Every value parses as a finite number.
    pub fn numeric(&self) -> Option<Vec<f64>> {
        self.values.iter().map(|v| v.parse::<f64>().ok().filter(|x| x.is_finite())).collect()
    }
}

/// Splits at commas that are outside `[...]`, `{...}` and quotes.
fn split_values(s: &str) -> std::result::Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    for c in s.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => {
                depth -= 1;
                if depth < 0 {
                    return Err(format!("unbalanced `{c}` in the values"));
                }
            }
            (None, ',') if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    if quote.is_some() {
        return Err("a quote in the values is not closed".into());
    }
    if depth != 0 {
        return Err("a bracket in the values is not closed".into());
    }
    if !(out.is_empty() && cur.trim().is_empty()) {
        out.push(cur.trim().to_string());
    }
    Ok(out)
}

/// The parameters of a sweep and the Cartesian product of their values.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid {
    pub params: Vec<Param>,
    len: usize,
}

impl Grid {
    /// Parses every `--param` and checks that no key is given twice and
    /// that the grid is not too large.
    pub fn parse(args: &[String]) -> Result<Grid> {
        if args.is_empty() {
            return Err(EvalError::input("--param", "give at least one --param KEY=V1,V2,..."));
        }
        let params = args.iter().map(|a| Param::parse(a)).collect::<Result<Vec<_>>>()?;
        Grid::new(params)
    }

    pub fn new(params: Vec<Param>) -> Result<Grid> {
        for (i, p) in params.iter().enumerate() {
            if let Some(q) = params[..i].iter().find(|q| q.key == p.key) {
                return Err(EvalError::input(
                    format!("--param {}", p.display()),
                    format!("`{}` is already swept by --param {}: give each key once", p.key, q.display()),
                ));
            }
        }
        let mut len = 1usize;
        for p in &params {
            len = len
                .checked_mul(p.values.len())
                .filter(|&n| n <= MAX_POINTS)
                .ok_or_else(|| EvalError::input("--param", format!("the grid {} has more than {MAX_POINTS} points", shape(&params))))?;
        }
        Ok(Grid { params, len })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `3 x 2 x 2`.
    pub fn shape(&self) -> String {
        shape(&self.params)
    }

    /// The value index of each parameter at point `k` (module docs).
    pub fn indices(&self, k: usize) -> Vec<usize> {
        let mut out = vec![0; self.params.len()];
        let mut rest = k;
        for (i, p) in self.params.iter().enumerate().rev() {
            out[i] = rest % p.values.len();
            rest /= p.values.len();
        }
        out
    }

    /// The point with these value indices.
    pub fn index_of(&self, indices: &[usize]) -> usize {
        self.params.iter().zip(indices).fold(0, |k, (p, &i)| k * p.values.len() + i)
    }

    /// The values of point `k`, one per parameter.
    pub fn values(&self, k: usize) -> Vec<&str> {
        self.indices(k).iter().zip(&self.params).map(|(&i, p)| p.values[i].as_str()).collect()
    }

    /// `a=1, b=x`: point `k` for messages.
    pub fn describe(&self, k: usize) -> String {
        self.params.iter().zip(self.values(k)).map(|(p, v)| format!("{}={v}", p.key)).collect::<Vec<_>>().join(", ")
    }

    /// `base` with point `k`'s overrides added after its own.
    pub fn scenario(&self, base: &Scenario, k: usize) -> Scenario {
        let mut s = base.clone();
        for (p, i) in self.params.iter().zip(self.indices(k)) {
            if p.is_scene() {
                s.scene_sets.push(p.assignment(i));
            } else {
                s.sets.push(p.assignment(i));
            }
        }
        s
    }

    /// Checks every value of every parameter alone over `base`, then every
    /// point, without rendering (scene, profile, frame count, map). An
    /// error names the `--param` (or the point) and says what is wrong.
    pub fn validate(&self, base: &Scenario) -> Result<()> {
        check_scenario(base)?;
        for p in &self.params {
            for v in 0..p.values.len() {
                let mut s = base.clone();
                if p.is_scene() {
                    s.scene_sets.push(p.assignment(v));
                } else {
                    s.sets.push(p.assignment(v));
                }
                check_scenario(&s)
                    .map_err(|e| EvalError::input(format!("--param {}", p.display()), format!("value {}: {e}", p.values[v])))?;
            }
        }
        if self.params.len() > 1 {
            for k in 0..self.len {
                check_scenario(&self.scenario(base, k))
                    .map_err(|e| EvalError::input(format!("point {k} of the grid ({})", self.describe(k)), e.to_string()))?;
            }
        }
        Ok(())
    }
}

fn shape(params: &[Param]) -> String {
    params.iter().map(|p| p.values.len().to_string()).collect::<Vec<_>>().join(" x ")
}

/// What `Scenario::run` would find wrong before rendering: the scene and
/// the profile with their overrides, `frames` against the trajectory, the
/// map of the route.
fn check_scenario(s: &Scenario) -> Result<()> {
    s.validate()?;
    let text = crate::pipeline::scene_text(&s.scene, &s.scene_sets)?;
    let scene = tofpipe_sim::scene::Scene::parse(&text, &s.scene)?;
    let net = tofpipe_sim::network::Network::build(&scene)?;
    let len = tofpipe_sim::trajectory::trajectory(&scene, &net)?.len();
    if let Some(n) = s.frames {
        if n == 0 {
            return Err(EvalError::input("--frames 0", "nothing to render; give at least 1"));
        }
        if len > 1 && n > len {
            return Err(EvalError::input(format!("--frames {n}"), format!("the trajectory has only {len} frames")));
        }
    }
    let count = s.frames.unwrap_or(len);
    if count > tofpipe_sim::output::MAX_FRAMES {
        return Err(EvalError::input(
            format!("{count} frames per point"),
            format!("at most {} frames per render; give --frames", tofpipe_sim::output::MAX_FRAMES),
        ));
    }
    if s.map {
        tofpipe_sim::map::landmark_map(&scene, &net)?;
    }
    Ok(())
}
