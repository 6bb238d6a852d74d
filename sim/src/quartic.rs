//! Real roots of a polynomial inside an interval, for the ray-torus quartic.
//!
//! Root isolation by derivatives: the roots of `p'` split `[lo, hi]` into
//! pieces on which `p` is monotone, so each piece holds at most one root,
//! found by Newton's method safeguarded by bisection. Applied recursively
//! down to the linear case. Exact to f64 round-off for simple roots; a
//! double root (a ray exactly tangent to the surface) is found only when `p`
//! reaches zero numerically, which is the measure-zero grazing case.

/// Evaluates `p` (coefficients highest degree first) at `x` by Horner.
#[inline(always)]
fn eval<const N: usize>(p: &[f64; N], x: f64) -> f64 {
    let mut acc = 0.0;
    for &c in p {
        acc = acc * x + c;
    }
    acc
}

/// Up to four roots, on the stack (the torus quartic's maximum).
#[derive(Debug, Clone, Copy, Default)]
pub struct Roots {
    n: usize,
    r: [f64; 4],
}

impl Roots {
    fn push(&mut self, x: f64) {
        if self.n < 4 {
            self.r[self.n] = x;
            self.n += 1;
        }
    }
    pub fn as_slice(&self) -> &[f64] {
        &self.r[..self.n]
    }
    pub fn len(&self) -> usize {
        self.n
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

/// The one root of monotone `p` on `[a, b]` given `p(a)` and `p(b)` of
/// opposite signs: Newton's method from the chord's zero, kept inside the
/// shrinking bracket by bisection.
fn monotone_root<const N: usize, const M: usize>(p: &[f64; N], dp: &[f64; M], mut a: f64, mut b: f64, mut fa: f64, fb: f64) -> f64 {
    // Start from the chord's zero (regula falsi), inside the bracket.
    let chord = a - fa * (b - a) / (fb - fa);
    let mut x = if chord > a && chord < b { chord } else { 0.5 * (a + b) };
    for _ in 0..100 {
        let fx = eval(p, x);
        if fx == 0.0 {
            return x;
        }
        if (fx < 0.0) == (fa < 0.0) {
            a = x;
            fa = fx;
        } else {
            b = x;
        }
        let d = eval(dp, x);
        let step = fx / d;
        // A Newton step at round-off size: x is the root to f64 precision
        // (without this, noise in fx near the root can send the step
        // outside the bracket and waste bisections).
        if d != 0.0 && step.abs() <= 1e-15 * (1.0 + x.abs()) {
            return x - step;
        }
        let newton = x - step;
        let next = if d != 0.0 && newton > a && newton < b { newton } else { 0.5 * (a + b) };
        if (next - x).abs() <= 1e-15 * (1.0 + x.abs()) || (b - a) <= 1e-15 * (1.0 + a.abs()) {
            return next;
        }
        x = next;
    }
    x
}

/// Real roots of `p` (highest degree first, degree at most 4) in
/// `[lo, hi]`, ascending. No allocation: this runs for every ray that
/// meets a bend's bounds.
pub fn roots_in(p: &[f64], lo: f64, hi: f64) -> Roots {
    let mut out = Roots::default();
    for_each_root_in(p, lo, hi, |x| {
        out.push(x);
        false
    });
    out
}

/// Calls `f` on the real roots of `p` (highest degree first, degree at most
/// 4) in `[lo, hi]` in ascending order, until `f` returns true; returns
/// whether it did. A ray wants only its first acceptable hit, so the roots
/// beyond it are never computed.
pub fn for_each_root_in(p: &[f64], lo: f64, hi: f64, mut f: impl FnMut(f64) -> bool) -> bool {
    roots_dyn(p, lo, hi, &mut f)
}

fn roots_dyn(p: &[f64], lo: f64, hi: f64, f: &mut dyn FnMut(f64) -> bool) -> bool {
    let Some(first) = p.iter().position(|&c| c != 0.0) else { return false };
    match p[first..] {
        [a, b] => {
            let x = -b / a;
            x >= lo && x <= hi && f(x)
        }
        [a, b, c] => quadratic(a, b, c, lo, hi, f),
        [a, b, c, d] => cubic(&[a, b, c, d], lo, hi, f),
        [a, b, c, d, e] => quartic(&[a, b, c, d, e], lo, hi, f),
        _ => false,
    }
}

/// The roots of `a x^2 + b x + c` (`a != 0`) in `[lo, hi]`, ascending, by
/// the closed form in its numerically stable arrangement.
fn quadratic(a: f64, b: f64, c: f64, lo: f64, hi: f64, f: &mut dyn FnMut(f64) -> bool) -> bool {
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return false;
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let (mut x0, mut x1) = if q == 0.0 { (-0.5 * b / a, -0.5 * b / a) } else { (q / a, c / q) };
    if x0 > x1 {
        std::mem::swap(&mut x0, &mut x1);
    }
    if x0 >= lo && x0 <= hi && f(x0) {
        return true;
    }
    x1 > x0 && x1 >= lo && x1 <= hi && f(x1)
}

/// `p'` of `p` of degree `N - 1` (`M = N - 1` coefficients).
#[inline(always)]
fn derivative<const N: usize, const M: usize>(p: &[f64; N]) -> [f64; M] {
    let mut dp = [0.0; M];
    for (i, d) in dp.iter_mut().enumerate() {
        *d = p[i] * (M - i) as f64;
    }
    dp
}

/// Up to 3 critical points in `(lo, hi)`, ascending, from `roots_of_dp`.
#[inline(always)]
fn cuts_of(lo: f64, hi: f64, roots_of_dp: impl FnOnce(&mut dyn FnMut(f64) -> bool)) -> ([f64; 6], usize) {
    let mut cuts = [0.0; 6];
    cuts[0] = lo;
    let mut nc = 1;
    roots_of_dp(&mut |c| {
        if c > cuts[nc - 1] && c < hi {
            cuts[nc] = c;
            nc += 1;
        }
        false
    });
    cuts[nc] = hi;
    (cuts, nc + 1)
}

fn cubic(p: &[f64; 4], lo: f64, hi: f64, f: &mut dyn FnMut(f64) -> bool) -> bool {
    let dp: [f64; 3] = derivative(p);
    let (cuts, n) = cuts_of(lo, hi, |g| {
        quadratic(dp[0], dp[1], dp[2], lo, hi, g);
    });
    pieces(p, &dp, &cuts[..n], hi, f)
}

fn quartic(p: &[f64; 5], lo: f64, hi: f64, f: &mut dyn FnMut(f64) -> bool) -> bool {
    let dp: [f64; 4] = derivative(p);
    let (cuts, n) = cuts_of(lo, hi, |g| {
        cubic(&dp, lo, hi, g);
    });
    pieces(p, &dp, &cuts[..n], hi, f)
}

/// The roots of `p` on the pieces between successive `cuts` (on each, `p`
/// is monotone: one root at most), ascending.
fn pieces<const N: usize, const M: usize>(p: &[f64; N], dp: &[f64; M], cuts: &[f64], hi: f64, f: &mut dyn FnMut(f64) -> bool) -> bool {
    let mut last: Option<f64> = None;
    let mut fa = eval(p, cuts[0]);
    for k in 0..cuts.len() - 1 {
        let (a, b) = (cuts[k], cuts[k + 1]);
        let fb = eval(p, b);
        let r = if fa == 0.0 {
            Some(a)
        } else if (fa < 0.0) != (fb < 0.0) {
            Some(monotone_root(p, dp, a, b, fa, fb))
        } else {
            None
        };
        fa = fb;
        if let Some(r) = r
            && last.is_none_or(|l| r - l > 1e-12)
        {
            last = Some(r);
            if f(r) {
                return true;
            }
        }
    }
    if let Some(l) = last
        && fa == 0.0
        && hi - l > 1e-12
    {
        return f(hi);
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn finds_all_roots_of_random_quartics() {
        for seed in 0..500u64 {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let mut r: Vec<f64> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
            r.sort_by(|a, b| a.partial_cmp(b).unwrap());
            if r.windows(2).any(|w| w[1] - w[0] < 1e-3) {
                continue;
            }
            // (x - r0)(x - r1)(x - r2)(x - r3) expanded.
            let mut p = vec![1.0];
            for &ri in &r {
                let mut q = vec![0.0; p.len() + 1];
                for (i, &c) in p.iter().enumerate() {
                    q[i] += c;
                    q[i + 1] -= c * ri;
                }
                p = q;
            }
            let found = roots_in(&p, -4.0, 4.0);
            let found = found.as_slice();
            assert_eq!(found.len(), 4, "seed {seed}: {r:?} -> {found:?}");
            for (a, b) in found.iter().zip(&r) {
                // Conditioning of well-separated roots: ~1e-12 absolute.
                assert!((a - b).abs() < 1e-9, "seed {seed}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn visits_roots_in_order_and_stops_when_told() {
        // (x - 1)(x - 2)(x + 0.5)(x - 3) = x^4 - 5.5 x^3 + 8 x^2 - 0.5 x - 3
        let p = [1.0, -5.5, 8.0, -0.5, -3.0];
        let mut seen = Vec::new();
        assert!(!for_each_root_in(&p, -1.0, 4.0, |x| {
            seen.push(x);
            false
        }));
        let want = [-0.5, 1.0, 2.0, 3.0];
        assert_eq!(seen.len(), 4, "{seen:?}");
        assert!(seen.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{seen:?}");
        // Stop at the first root above 1.5: the ones after it are not visited.
        let mut visited = 0;
        assert!(for_each_root_in(&p, -1.0, 4.0, |x| {
            visited += 1;
            x > 1.5
        }));
        assert_eq!(visited, 3);
        // The interval cuts: only the roots inside [0, 2.5].
        assert_eq!(roots_in(&p, 0.0, 2.5).len(), 2);
        // Quadratics by the closed form: x^2 - 3x + 2, and a double root.
        assert_eq!(roots_in(&[1.0, -3.0, 2.0], -10.0, 10.0).as_slice(), &[1.0, 2.0]);
        assert_eq!(roots_in(&[1.0, -2.0, 1.0], -10.0, 10.0).as_slice(), &[1.0]);
    }

    #[test]
    fn no_roots_for_positive_polynomial() {
        // x^4 + 1 has no real roots.
        assert!(roots_in(&[1.0, 0.0, 0.0, 0.0, 1.0], -10.0, 10.0).is_empty());
    }
}
