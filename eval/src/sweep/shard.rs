//! One part of a grid, for running a sweep on several machines.
//!
//! Point `k` belongs to shard `k mod N` (round robin): every shard gets
//! points from all over the grid, so a parameter that makes points slow
//! (more multipath bounces, more subpixels) slows every shard alike.
//!
//! Where the shard comes from, first match wins:
//!
//! 1. `--shard I/N`;
//! 2. `--shard-count N` with the index from `JOB_COMPLETION_INDEX` (a
//!    Kubernetes Indexed Job) or else `SLURM_ARRAY_TASK_ID`;
//! 3. `SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT` (a Slurm job
//!    array `--array=0-(N-1)`);
//! 4. none: the whole grid.

use crate::error::{EvalError, Result};
use serde::{Deserialize, Serialize};

/// Shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// `I/N` with `0 <= I < N`.
    pub fn parse(s: &str) -> Result<Shard> {
        let bad = |m: &str| EvalError::input(format!("--shard {s}"), m.to_string());
        let (i, n) = s.split_once('/').ok_or_else(|| bad("expected I/N, e.g. 0/4 (shard I of N, counted from 0)"))?;
        let index = i.trim().parse::<usize>().map_err(|_| bad("I of I/N is not a whole number"))?;
        let count = n.trim().parse::<usize>().map_err(|_| bad("N of I/N is not a whole number"))?;
        Shard::new(index, count).map_err(|m| bad(&m))
    }

    fn new(index: usize, count: usize) -> std::result::Result<Shard, String> {
        if count == 0 {
            return Err("N must be at least 1".into());
        }
        if index >= count {
            return Err(format!("I = {index} must be below N = {count} (shards are counted from 0)"));
        }
        Ok(Shard { index, count })
    }

    /// Whether point `k` is this shard's.
    pub fn contains(&self, k: usize) -> bool {
        k % self.count == self.index
    }

    /// The points of a grid of `len` points that are this shard's.
    pub fn points(&self, len: usize) -> impl Iterator<Item = usize> + use<> {
        (self.index..len).step_by(self.count)
    }

    /// The shard of `point` among `count`.
    pub fn of(point: usize, count: usize) -> Shard {
        Shard { index: point % count, count }
    }

    /// The shard to run (module docs), from the options and `env` (a
    /// variable's value by name); `None`: the whole grid.
    pub fn resolve(shard: Option<&str>, shard_count: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<Option<Shard>> {
        if let Some(s) = shard {
            return Shard::parse(s).map(Some);
        }
        let var = |name: &str| -> Result<Option<usize>> {
            match env(name) {
                None => Ok(None),
                Some(v) if v.trim().is_empty() => Ok(None),
                Some(v) => v
                    .trim()
                    .parse::<usize>()
                    .map(Some)
                    .map_err(|_| EvalError::input(format!("{name}={v}"), "is not a whole number; give --shard I/N instead")),
            }
        };
        if let Some(count) = shard_count {
            let (name, index) = match var("JOB_COMPLETION_INDEX")? {
                Some(i) => ("JOB_COMPLETION_INDEX", i),
                None => match var("SLURM_ARRAY_TASK_ID")? {
                    Some(i) => ("SLURM_ARRAY_TASK_ID", i),
                    None => {
                        return Err(EvalError::input(
                            format!("--shard-count {count}"),
                            "takes the shard's index from JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) or SLURM_ARRAY_TASK_ID, and neither is set; give --shard I/N",
                        ));
                    }
                },
            };
            return Shard::new(index, count)
                .map(Some)
                .map_err(|m| EvalError::input(format!("--shard-count {count} with {name}={index}"), m));
        }
        if let Some(index) = var("SLURM_ARRAY_TASK_ID")? {
            let count = match var("SLURM_ARRAY_TASK_COUNT")? {
                Some(n) => n,
                None => match (var("SLURM_ARRAY_TASK_MIN")?, var("SLURM_ARRAY_TASK_MAX")?) {
                    (Some(0), Some(max)) => max + 1,
                    _ => {
                        return Err(EvalError::input(
                            format!("SLURM_ARRAY_TASK_ID={index}"),
                            "is set but SLURM_ARRAY_TASK_COUNT is not: give --shard I/N",
                        ));
                    }
                },
            };
            return Shard::new(index, count).map(Some).map_err(|m| {
                EvalError::input(
                    format!("SLURM_ARRAY_TASK_ID={index} of SLURM_ARRAY_TASK_COUNT={count}"),
                    format!("{m}; submit the array as --array=0-{} or give --shard I/N", count.saturating_sub(1)),
                )
            });
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |n| vars.iter().find(|(k, _)| *k == n).map(|(_, v)| v.to_string())
    }

    #[test]
    fn explicit_then_kubernetes_then_slurm() {
        let none = env(&[]);
        assert_eq!(Shard::resolve(None, None, &none).unwrap(), None);
        assert_eq!(Shard::resolve(Some("1/3"), None, &none).unwrap(), Some(Shard { index: 1, count: 3 }));
        assert!(Shard::resolve(Some("3/3"), None, &none).is_err());
        assert!(Shard::resolve(Some("x"), None, &none).is_err());
        assert!(Shard::resolve(None, Some(2), &none).is_err());
        let slurm = env(&[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "4")]);
        assert_eq!(Shard::resolve(None, None, &slurm).unwrap(), Some(Shard { index: 2, count: 4 }));
        assert_eq!(Shard::resolve(Some("0/1"), None, &slurm).unwrap(), Some(Shard { index: 0, count: 1 }));
        let k8s = env(&[("JOB_COMPLETION_INDEX", "1"), ("SLURM_ARRAY_TASK_ID", "3")]);
        assert_eq!(Shard::resolve(None, Some(2), &k8s).unwrap(), Some(Shard { index: 1, count: 2 }));
        let old_slurm = env(&[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_ARRAY_TASK_MAX", "2")]);
        assert_eq!(Shard::resolve(None, None, &old_slurm).unwrap(), Some(Shard { index: 1, count: 3 }));
        let past = env(&[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")]);
        assert!(Shard::resolve(None, None, &past).unwrap_err().to_string().contains("--array=0-3"));
        let s = Shard { index: 1, count: 3 };
        assert_eq!(s.points(8).collect::<Vec<_>>(), [1, 4, 7]);
        assert!(s.contains(4) && !s.contains(5));
    }
}
