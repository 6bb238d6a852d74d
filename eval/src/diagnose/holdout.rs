//! `--holdout SPEC`: which frames are held out of the fit.
//!
//! * `every:N` (N >= 2): every N-th frame, starting with frame N - 1
//!   (positions in `dataset.json`'s frame list, from 0), so with `every:4`
//!   frames 3, 7, 11, ... are held out.
//! * `frames:A-B`: frames A to B, both included (positions, from 0).
//! * `recording:PATH`: for a recording without poses (a MESA folder,
//!   measured arrays): every frame of `--measured` is fitted, and the
//!   frames of PATH, another recording of the same camera, are held out.

use crate::error::{EvalError, Result};
use std::path::PathBuf;

/// A parsed `--holdout`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Holdout {
    Every(usize),
    Frames(usize, usize),
    /// Another recording of the same camera, held out whole.
    Recording(PathBuf),
}

impl Default for Holdout {
    fn default() -> Self {
        Holdout::Every(4)
    }
}

impl std::fmt::Display for Holdout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Holdout::Every(n) => write!(f, "every:{n}"),
            Holdout::Frames(a, b) => write!(f, "frames:{a}-{b}"),
            Holdout::Recording(p) => write!(f, "recording:{}", p.display()),
        }
    }
}

/// The fewest training frames a fit accepts: two halves of two frames
/// each for the consistency checks.
pub const MIN_TRAIN: usize = 4;

impl Holdout {
    pub fn parse(spec: &str) -> Result<Holdout> {
        let bad =
            |m: &str| EvalError::input(format!("--holdout {spec}"), format!("{m}; valid: every:N (N >= 2), frames:A-B or recording:PATH"));
        let (kind, arg) = spec.split_once(':').ok_or_else(|| bad("no `:`"))?;
        match kind.trim() {
            "every" => {
                let n: usize = arg.trim().parse().map_err(|_| bad("N is not a whole number"))?;
                if n < 2 {
                    return Err(bad("N must be at least 2 (every:1 would hold out every frame)"));
                }
                Ok(Holdout::Every(n))
            }
            "frames" => {
                let (a, b) = arg.split_once('-').ok_or_else(|| bad("expected A-B"))?;
                let a: usize = a.trim().parse().map_err(|_| bad("A is not a whole number"))?;
                let b: usize = b.trim().parse().map_err(|_| bad("B is not a whole number"))?;
                if b < a {
                    return Err(bad("B is before A"));
                }
                Ok(Holdout::Frames(a, b))
            }
            "recording" if !arg.trim().is_empty() => Ok(Holdout::Recording(PathBuf::from(arg.trim()))),
            "recording" => Err(bad("no PATH")),
            _ => Err(bad("unknown kind")),
        }
    }

    /// `(train, held_out)` positions of `count` frames; errors when either
    /// side is too small.
    pub fn split(&self, count: usize) -> Result<(Vec<usize>, Vec<usize>)> {
        self.split_min(count, MIN_TRAIN)
    }

    /// [`Holdout::split`] with at least `min_train` training frames (a
    /// recording without a twin needs only two: the noise law's spread).
    pub fn split_min(&self, count: usize, min_train: usize) -> Result<(Vec<usize>, Vec<usize>)> {
        if let Holdout::Recording(p) = self {
            return Err(EvalError::input(
                format!("--holdout {self}"),
                format!(
                    "holds out another recording ({}), which only a recording without poses can use; give every:N or frames:A-B",
                    p.display()
                ),
            ));
        }
        let held = |i: usize| match *self {
            Holdout::Every(n) => i % n == n - 1,
            Holdout::Frames(a, b) => (a..=b).contains(&i),
            Holdout::Recording(_) => false,
        };
        let (h, t): (Vec<usize>, Vec<usize>) = (0..count).partition(|&i| held(i));
        let what = format!("--holdout {self}");
        if h.is_empty() {
            return Err(EvalError::input(what, format!("holds out no frame of the {count}")));
        }
        if t.len() < min_train {
            return Err(EvalError::input(what, format!("leaves {} training frames of {count}; at least {min_train} are needed", t.len())));
        }
        Ok((t, h))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_split() {
        let (t, h) = Holdout::parse("every:4").unwrap().split(9).unwrap();
        assert_eq!(h, vec![3, 7]);
        assert_eq!(t, vec![0, 1, 2, 4, 5, 6, 8]);
        let (_, h) = Holdout::parse("frames:2-3").unwrap().split(8).unwrap();
        assert_eq!(h, vec![2, 3]);
        assert!(Holdout::parse("every:1").is_err());
        assert!(Holdout::parse("frames:3-2").is_err());
        assert!(Holdout::parse("half").is_err());
        assert!(Holdout::parse("frames:0-5").unwrap().split(8).is_err());
        assert!(Holdout::parse("frames:10-12").unwrap().split(8).is_err());
        assert_eq!(Holdout::parse("recording:a/Y2").unwrap(), Holdout::Recording("a/Y2".into()));
        assert!(Holdout::parse("recording:").is_err());
        assert!(Holdout::parse("recording:a/Y2").unwrap().split(8).is_err());
        let (t, h) = Holdout::parse("every:2").unwrap().split_min(4, 2).unwrap();
        assert_eq!((t, h), (vec![0, 2], vec![1, 3]));
    }
}
