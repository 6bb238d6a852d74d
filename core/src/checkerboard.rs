//! Inner corners of a checkerboard in an amplitude image: the detector
//! behind stage 1 of the grasping paper's calibration (section II.B: the
//! lens and the chip's alignment calibrated from intensity images of a
//! checkerboard, then [`crate::zhang`]).
//!
//! Made for low-resolution time-of-flight amplitude images (176 x 144 of the
//! SR3000): noise that is large on the dark squares, vignetting, a point
//! spread of about a pixel, squares only 5 - 15 px wide, strong barrel
//! distortion (the SR4000's `k1 = -0.93`).
//!
//! | step | what |
//! |---|---|
//! | fill | non-finite pixels take the mean of their finite neighbours (repeated until none is left) |
//! | normalise | the 2nd and 98th percentiles map to 0 and 1, so that thresholds do not depend on the amplitude's unit |
//! | response | saddle ("x-corner") response `-det H` of the image smoothed by a Gaussian of [`DetectorOptions::sigma_px`]; local maxima in 5 x 5 windows above [`DetectorOptions::relative_threshold`] times the `nx ny`-th strongest are the candidates |
//! | grid | from each of the strongest candidates: its four neighbours along the two edge directions of its Hessian (`d^T H d = 0`), then growth by linear extrapolation and parallelograms, accepting a candidate within 0.3 steps of the prediction that passes the x-corner test (opposite quadrants alike, adjacent ones different) |
//! | orient | transposed where needed so that the grid has `nx` columns; mirrored so that board `x` and `y` keep the image's handedness; turned by 180 degrees so that the square at board `(0, 0)` is dark |
//! | verify | every square darker or brighter than each of its neighbours as the pattern says |
//! | refine | the gradient-orthogonality estimate of sub-pixel corners (each gradient in the window is perpendicular to the line from the corner to its pixel), Gaussian-weighted, iterated |
//!
//! # The board and its orientation
//!
//! A board of `nx x ny` inner corners has `(nx + 1) x (ny + 1)` squares.
//! The corner `(i, j)` is at board coordinates `(i s, j s)` for a square
//! side `s`; the square beyond the corner `(0, 0)` at negative `x` and `y`
//! (the board's first square) is dark, and the board is seen from its
//! front (board `x` to the right and `y` down in the image when it faces
//! the camera upright). Only a board with an odd number of squares along
//! one side and an even number along the other has a unique orientation:
//! turned by 180 degrees, a board with odd x odd or even x even squares
//! looks the same, and the corner order would be ambiguous. [`find_corners`]
//! refuses such boards ([`CheckerboardError::Ambiguous`]); `nx + ny` must
//! be odd (7 x 6 squares: 6 x 5 inner corners).

use std::collections::BTreeMap;

/// Everything that can go wrong finding a checkerboard.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CheckerboardError {
    /// The amplitude slice is not `width * height` long, or the image is
    /// too small to hold a board.
    #[error("amplitude image: {len} values for {width} x {height} pixels (at least 8 x 8)")]
    Size { len: usize, width: usize, height: usize },
    /// Fewer than 2 inner corners along a side.
    #[error("a board needs at least 2 x 2 inner corners; got {nx} x {ny}")]
    TooSmall { nx: usize, ny: usize },
    /// A board whose 180-degree turn looks the same (module docs).
    #[error(
        "a board of {nx} x {ny} inner corners ({} x {} squares) looks the same turned by 180 degrees; use one with an odd number of squares along one side and an even number along the other",
        nx + 1,
        ny + 1
    )]
    Ambiguous { nx: usize, ny: usize },
    /// The image has no finite pixel, or no contrast.
    #[error("the amplitude image has no finite pixel or no contrast")]
    NoContrast,
    /// No grid of the asked size was found.
    #[error("no checkerboard of {nx} x {ny} inner corners found ({candidates} saddle candidates, largest grid {largest_grid} corners)")]
    NotFound { nx: usize, ny: usize, candidates: usize, largest_grid: usize },
    /// An option out of its range.
    #[error("detector option: {0}")]
    Option(String),
}

/// Result of this module.
pub type Result<T> = std::result::Result<T, CheckerboardError>;

/// Detector settings; the defaults suit a 176 x 144 amplitude image with
/// squares of 5 - 20 px (assumed; tuned on the rendered boards of the
/// tests).
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorOptions {
    /// Gaussian smoothing before the saddle response, px (about a fifth of
    /// the smallest square: 1.0 for squares from 5 px).
    pub sigma_px: f64,
    /// Candidates keep a saddle response of at least this fraction of the
    /// `nx ny`-th strongest one's.
    pub relative_threshold: f64,
    /// The strongest candidates each tried as the seed of a grid.
    pub max_seeds: usize,
    /// Gaussian smoothing of the image the sub-pixel refinement reads, px.
    pub refine_sigma_px: f64,
}

impl Default for DetectorOptions {
    fn default() -> Self {
        DetectorOptions { sigma_px: 1.0, relative_threshold: 0.1, max_seeds: 15, refine_sigma_px: 0.7 }
    }
}

/// The inner corners of a board of `inner = (nx, ny)` inner corners in the
/// amplitude image (`width x height`, row-major; non-finite pixels are
/// tolerated), with [`DetectorOptions::default`]. The corners are image
/// points `(u, v)` (pixel centres at integers, [`crate::camera`]) in board
/// order: corner `(i, j)` at index `j nx + i` (module docs for the
/// orientation).
pub fn find_corners(amplitude: &[f32], width: usize, height: usize, inner: (usize, usize)) -> Result<Vec<(f64, f64)>> {
    find_corners_with(amplitude, width, height, inner, &DetectorOptions::default())
}

/// [`find_corners`] with explicit options.
pub fn find_corners_with(
    amplitude: &[f32],
    width: usize,
    height: usize,
    inner: (usize, usize),
    opts: &DetectorOptions,
) -> Result<Vec<(f64, f64)>> {
    let (nx, ny) = inner;
    if amplitude.len() != width * height || width < 8 || height < 8 {
        return Err(CheckerboardError::Size { len: amplitude.len(), width, height });
    }
    if nx < 2 || ny < 2 {
        return Err(CheckerboardError::TooSmall { nx, ny });
    }
    if (nx + ny) % 2 == 0 {
        return Err(CheckerboardError::Ambiguous { nx, ny });
    }
    // `contains` is false for NaN.
    let valid = (0.3..=10.0).contains(&opts.sigma_px)
        && (0.0..=10.0).contains(&opts.refine_sigma_px)
        && (0.0..=1.0).contains(&opts.relative_threshold)
        && opts.max_seeds > 0;
    if !valid {
        return Err(CheckerboardError::Option(format!(
            "{opts:?}: sigma_px in [0.3, 10], refine_sigma_px in [0, 10], relative_threshold in [0, 1], max_seeds >= 1"
        )));
    }
    let img = normalised(amplitude, width, height)?;
    let smooth = gaussian(&img, opts.sigma_px);
    let hess = hessian(&smooth);
    let cands = candidates(&hess, nx * ny, opts.relative_threshold);
    let not_found = |largest_grid: usize| CheckerboardError::NotFound { nx, ny, candidates: cands.len(), largest_grid };
    if cands.len() < nx * ny {
        return Err(not_found(0));
    }
    let mut largest = 0;
    for seed in 0..cands.len().min(opts.max_seeds) {
        let grid = grow(&cands, seed, &smooth, nx, ny);
        largest = largest.max(grid.len());
        if let Some(corners) = oriented(&grid, &cands, &smooth, nx, ny)
            && !extends(&corners, &cands, &smooth, nx, ny)
        {
            // The refinement's model is multiplicative shading: the
            // amplitude without the normalisation's offset.
            let mut fine = gaussian(&img, opts.refine_sigma_px);
            let offset = img.offset;
            fine.px.iter_mut().for_each(|v| *v += offset);
            return Ok(refine(&fine, &corners, nx, ny));
        }
    }
    Err(not_found(largest))
}

/// An f64 image with clamped reads and bilinear sampling.
#[derive(Debug, Clone)]
struct Image {
    w: usize,
    h: usize,
    px: Vec<f64>,
    /// What the normalisation took off (0 where none): adding it back
    /// gives the amplitude over the normalisation's range.
    offset: f64,
}

impl Image {
    fn at(&self, x: isize, y: isize) -> f64 {
        let xc = x.clamp(0, self.w as isize - 1) as usize;
        let yc = y.clamp(0, self.h as isize - 1) as usize;
        self.px[yc * self.w + xc]
    }

    fn bilinear(&self, x: f64, y: f64) -> f64 {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (xi, yi) = (x0 as isize, y0 as isize);
        let top = self.at(xi, yi) * (1.0 - fx) + self.at(xi + 1, yi) * fx;
        let bottom = self.at(xi, yi + 1) * (1.0 - fx) + self.at(xi + 1, yi + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// Non-finite pixels filled from their neighbours, then the 2nd and 98th
/// percentiles mapped to 0 and 1.
fn normalised(amplitude: &[f32], w: usize, h: usize) -> Result<Image> {
    let mut px: Vec<f64> = amplitude.iter().map(|&a| if a.is_finite() { f64::from(a) } else { f64::NAN }).collect();
    let mut finite: Vec<f64> = px.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return Err(CheckerboardError::NoContrast);
    }
    finite.sort_by(f64::total_cmp);
    let lo = finite[finite.len() / 50];
    let hi = finite[(finite.len() * 49) / 50];
    let range = hi - lo;
    if range.is_nan() || range <= 1e-12 * hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE) {
        return Err(CheckerboardError::NoContrast);
    }
    // Each pass fills the holes that touch a finite pixel; a hole of any
    // size closes within max(w, h) passes.
    let mut missing: Vec<usize> = (0..px.len()).filter(|&i| px[i].is_nan()).collect();
    while !missing.is_empty() {
        let mut fills = Vec::new();
        for &i in &missing {
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            let (mut s, mut n) = (0.0, 0);
            for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)] {
                let (xx, yy) = (x + dx, y + dy);
                if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                    let v = px[yy as usize * w + xx as usize];
                    if v.is_finite() {
                        s += v;
                        n += 1;
                    }
                }
            }
            if n > 0 {
                fills.push((i, s / f64::from(n)));
            }
        }
        if fills.is_empty() {
            break;
        }
        for &(i, v) in &fills {
            px[i] = v;
        }
        missing.retain(|&i| px[i].is_nan());
    }
    for v in &mut px {
        *v = (*v - lo) / range;
    }
    Ok(Image { w, h, px, offset: lo / range })
}

/// Separable Gaussian blur (clamped borders); `sigma` 0 copies.
fn gaussian(img: &Image, sigma: f64) -> Image {
    if sigma <= 0.0 {
        return img.clone();
    }
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r).map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let ks: f64 = k.iter().sum();
    let (w, h) = (img.w, img.h);
    let mut tmp = Image { w, h, px: vec![0.0; w * h], offset: img.offset };
    for y in 0..h {
        for x in 0..w {
            let s: f64 = (-r..=r).zip(&k).map(|(d, kk)| kk * img.at(x as isize + d, y as isize)).sum();
            tmp.px[y * w + x] = s / ks;
        }
    }
    let mut out = Image { w, h, px: vec![0.0; w * h], offset: img.offset };
    for y in 0..h {
        for x in 0..w {
            let s: f64 = (-r..=r).zip(&k).map(|(d, kk)| kk * tmp.at(x as isize, y as isize + d)).sum();
            out.px[y * w + x] = s / ks;
        }
    }
    out
}

/// Second derivatives per pixel (finite differences).
struct Hessian {
    w: usize,
    h: usize,
    xx: Vec<f64>,
    yy: Vec<f64>,
    xy: Vec<f64>,
}

impl Hessian {
    /// Saddle response `-det H` (positive at a saddle).
    fn response(&self, i: usize) -> f64 {
        self.xy[i] * self.xy[i] - self.xx[i] * self.yy[i]
    }

    /// The two unit directions along which the second derivative
    /// vanishes: the edges of an x-corner.
    fn edge_directions(&self, i: usize) -> Option<((f64, f64), (f64, f64))> {
        let (a, b, c) = (self.xx[i], self.xy[i], self.yy[i]);
        let mean = 0.5 * (a + c);
        let root = (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let (l1, l2) = (mean + root, mean - root);
        if !(l1 > 0.0 && l2 < 0.0) {
            return None;
        }
        // Eigenvector of l1.
        let (vx, vy) = if (a - c).abs() + b.abs() < 1e-300 {
            (1.0, 0.0)
        } else {
            let t = 0.5 * (2.0 * b).atan2(a - c);
            (t.cos(), t.sin())
        };
        let (wx, wy) = (-vy, vx);
        let (p, q) = ((-l2).sqrt(), l1.sqrt());
        let d1 = (p * vx + q * wx, p * vy + q * wy);
        let d2 = (p * vx - q * wx, p * vy - q * wy);
        let n1 = d1.0.hypot(d1.1);
        let n2 = d2.0.hypot(d2.1);
        Some(((d1.0 / n1, d1.1 / n1), (d2.0 / n2, d2.1 / n2)))
    }
}

fn hessian(img: &Image) -> Hessian {
    let (w, h) = (img.w, img.h);
    let n = w * h;
    let (mut xx, mut yy, mut xy) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let i = y as usize * w + x as usize;
            let c = img.at(x, y);
            xx[i] = img.at(x + 1, y) - 2.0 * c + img.at(x - 1, y);
            yy[i] = img.at(x, y + 1) - 2.0 * c + img.at(x, y - 1);
            xy[i] = 0.25 * (img.at(x + 1, y + 1) - img.at(x + 1, y - 1) - img.at(x - 1, y + 1) + img.at(x - 1, y - 1));
        }
    }
    Hessian { w, h, xx, yy, xy }
}

/// A saddle candidate: sub-pixel position, response and edge directions.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    x: f64,
    y: f64,
    response: f64,
    edges: ((f64, f64), (f64, f64)),
}

/// Local maxima of the saddle response (5 x 5, 2 px from the border),
/// strongest first, above `relative` times the `k`-th strongest.
fn candidates(hess: &Hessian, k: usize, relative: f64) -> Vec<Candidate> {
    let (w, h) = (hess.w, hess.h);
    let mut out = Vec::new();
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let i = y * w + x;
            let r = hess.response(i);
            if r.is_nan() || r <= 0.0 {
                continue;
            }
            let mut is_max = true;
            'window: for dy in -2isize..=2 {
                for dx in -2isize..=2 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let j = (y as isize + dy) as usize * w + (x as isize + dx) as usize;
                    let rj = hess.response(j);
                    // Ties go to the first pixel in row-major order.
                    if rj > r || (rj == r && (dy < 0 || (dy == 0 && dx < 0))) {
                        is_max = false;
                        break 'window;
                    }
                }
            }
            if !is_max {
                continue;
            }
            let Some(edges) = hess.edge_directions(i) else { continue };
            // Quadratic peak interpolation per axis.
            let peak = |a: f64, b: f64, c: f64| {
                let den = a - 2.0 * b + c;
                if den < 0.0 { (0.5 * (a - c) / den).clamp(-0.5, 0.5) } else { 0.0 }
            };
            let ox = peak(hess.response(i - 1), r, hess.response(i + 1));
            let oy = peak(hess.response(i - w), r, hess.response(i + w));
            out.push(Candidate { x: x as f64 + ox, y: y as f64 + oy, response: r, edges });
        }
    }
    out.sort_by(|a, b| b.response.total_cmp(&a.response).then(a.y.total_cmp(&b.y)).then(a.x.total_cmp(&b.x)));
    if out.len() >= k {
        let t = relative * out[k - 1].response;
        out.retain(|c| c.response >= t);
    }
    // Bounds the growth's work on a noisy image.
    out.truncate(8 * k + 64);
    out
}

type Grid = BTreeMap<(i64, i64), usize>;
/// An image point or vector `(u, v)`, px.
type Point = (f64, f64);

/// The nearest candidate to `from` along `dir` (within 25 degrees), none
/// closer than 2.5 px.
fn neighbour_along(cands: &[Candidate], from: usize, dir: (f64, f64), used: &[bool]) -> Option<usize> {
    let c = cands[from];
    let cos_max = 25f64.to_radians().cos();
    let mut best: Option<(f64, usize)> = None;
    for (k, o) in cands.iter().enumerate() {
        if k == from || used[k] {
            continue;
        }
        let (dx, dy) = (o.x - c.x, o.y - c.y);
        let d = dx.hypot(dy);
        if d < 2.5 {
            continue;
        }
        if (dx * dir.0 + dy * dir.1) / d < cos_max {
            continue;
        }
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, k));
        }
    }
    best.map(|(_, k)| k)
}

/// The x-corner test at `(x, y)` with local grid steps `sa`, `sb`: the
/// image at the four square centres around the corner alternates, the
/// opposite squares alike.
fn is_x_corner(img: &Image, x: f64, y: f64, sa: (f64, f64), sb: (f64, f64)) -> bool {
    // At two distances along the diagonals: 0.3 of a step stays inside
    // the four squares at any perspective, 0.45 is near their centres. A
    // junction at the board's edge (two squares and the margin) fails at
    // 0.3 at least, where its margin side is uniform.
    [0.3, 0.45].iter().all(|&f| {
        let at = |a: f64, b: f64| img.bilinear(x + f * (a * sa.0 + b * sb.0), y + f * (a * sa.1 + b * sb.1));
        let (q1, q3) = (at(1.0, 1.0), at(-1.0, -1.0));
        let (q2, q4) = (at(1.0, -1.0), at(-1.0, 1.0));
        let gap = (0.5 * (q1 + q3) - 0.5 * (q2 + q4)).abs();
        // A twentieth of the normalised image's range at least (assumed;
        // the far, tilted, vignetted squares of the tests keep more than
        // 0.15), opposite squares closer to each other than half the gap.
        let separated = q1.min(q3) - q2.max(q4) > 0.05 || q2.min(q4) - q1.max(q3) > 0.05;
        separated && (q1 - q3).abs() < 0.5 * gap && (q2 - q4).abs() < 0.5 * gap
    })
}

/// True where the complete grid `c` (board order) would grow by a row or
/// column of x-corners on some side: a larger board than asked for.
fn extends(c: &[(f64, f64)], cands: &[Candidate], img: &Image, nx: usize, ny: usize) -> bool {
    let at = |i: usize, j: usize| c[j * nx + i];
    // Each side: the cells of its outer line and the one inside.
    let sides: [Vec<(Point, Point)>; 4] = [
        (0..ny).map(|j| (at(0, j), at(1, j))).collect(),
        (0..ny).map(|j| (at(nx - 1, j), at(nx - 2, j))).collect(),
        (0..nx).map(|i| (at(i, 0), at(i, 1))).collect(),
        (0..nx).map(|i| (at(i, ny - 1), at(i, ny - 2))).collect(),
    ];
    for side in sides {
        let mut hits = 0;
        for (n, &(edge, inside)) in side.iter().enumerate() {
            let st = (edge.0 - inside.0, edge.1 - inside.1);
            let p = (edge.0 + st.0, edge.1 + st.1);
            let tol = 0.3 * st.0.hypot(st.1);
            // The step along the side, at this cell.
            let (a, b) = if n + 1 < side.len() { (side[n + 1].0, edge) } else { (edge, side[n - 1].0) };
            let along = (a.0 - b.0, a.1 - b.1);
            if cands.iter().any(|k| (k.x - p.0).hypot(k.y - p.1) <= tol && is_x_corner(img, k.x, k.y, st, along)) {
                hits += 1;
            }
        }
        if hits >= 2 && 2 * hits >= side.len() {
            return true;
        }
    }
    false
}

/// Grows a grid from candidate `seed`; the grid's extent never exceeds
/// what `nx x ny` (either way round) allows.
fn grow(cands: &[Candidate], seed: usize, img: &Image, nx: usize, ny: usize) -> Grid {
    let mut grid = Grid::new();
    let mut used = vec![false; cands.len()];
    let s = cands[seed];
    let (da, db) = s.edges;
    let plus_a = neighbour_along(cands, seed, da, &used);
    let minus_a = neighbour_along(cands, seed, (-da.0, -da.1), &used);
    let plus_b = neighbour_along(cands, seed, db, &used);
    let minus_b = neighbour_along(cands, seed, (-db.0, -db.1), &used);
    let step = |k: Option<usize>| k.map(|k| (cands[k].x - s.x, cands[k].y - s.y));
    let sa = step(plus_a).or(step(minus_a).map(|(x, y)| (-x, -y)));
    let sb = step(plus_b).or(step(minus_b).map(|(x, y)| (-x, -y)));
    let (Some(sa), Some(sb)) = (sa, sb) else { return grid };
    if !is_x_corner(img, s.x, s.y, sa, sb) {
        return grid;
    }
    grid.insert((0, 0), seed);
    used[seed] = true;
    for (cell, k) in [((1, 0), plus_a), ((-1, 0), minus_a), ((0, 1), plus_b), ((0, -1), minus_b)] {
        if let Some(k) = k {
            let c = cands[k];
            if !used[k] && is_x_corner(img, c.x, c.y, sa, sb) {
                grid.insert(cell, k);
                used[k] = true;
            }
        }
    }
    let (big, small) = (nx.max(ny) as i64, nx.min(ny) as i64);
    let fits = |grid: &Grid, cell: (i64, i64)| {
        let (mut x0, mut x1, mut y0, mut y1) = (cell.0, cell.0, cell.1, cell.1);
        for &(i, j) in grid.keys() {
            x0 = x0.min(i);
            x1 = x1.max(i);
            y0 = y0.min(j);
            y1 = y1.max(j);
        }
        let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
        bw.max(bh) <= big && bw.min(bh) <= small
    };
    let pos = |grid: &Grid, cell: (i64, i64)| grid.get(&cell).map(|&k| (cands[k].x, cands[k].y));
    loop {
        let mut frontier: Vec<(i64, i64)> = Vec::new();
        for &(i, j) in grid.keys() {
            for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                let c = (i + di, j + dj);
                if !grid.contains_key(&c) && !frontier.contains(&c) {
                    frontier.push(c);
                }
            }
        }
        frontier.sort_unstable();
        let mut added = false;
        for cell in frontier {
            if grid.contains_key(&cell) || !fits(&grid, cell) {
                continue;
            }
            let (i, j) = cell;
            // Predictions and the local steps along i and j.
            let (mut px, mut py, mut n) = (0.0, 0.0, 0.0);
            let (mut step_i, mut step_j): (Option<Point>, Option<Point>) = (None, None);
            for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                if let (Some(p1), Some(p2)) = (pos(&grid, (i - di, j - dj)), pos(&grid, (i - 2 * di, j - 2 * dj))) {
                    px += 2.0 * p1.0 - p2.0;
                    py += 2.0 * p1.1 - p2.1;
                    n += 1.0;
                    let st = ((p1.0 - p2.0) * (di + dj) as f64, (p1.1 - p2.1) * (di + dj) as f64);
                    if di != 0 {
                        step_i.get_or_insert(st);
                    } else {
                        step_j.get_or_insert(st);
                    }
                }
            }
            for (di, dj) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                if let (Some(a), Some(b), Some(c)) = (pos(&grid, (i - di, j)), pos(&grid, (i, j - dj)), pos(&grid, (i - di, j - dj))) {
                    px += a.0 + b.0 - c.0;
                    py += a.1 + b.1 - c.1;
                    n += 1.0;
                    step_i.get_or_insert(((b.0 - c.0) * di as f64, (b.1 - c.1) * di as f64));
                    step_j.get_or_insert(((a.0 - c.0) * dj as f64, (a.1 - c.1) * dj as f64));
                }
            }
            let (si, sj) = (step_i.unwrap_or(sa), step_j.unwrap_or(sb));
            if n == 0.0 {
                continue;
            }
            let (px, py) = (px / n, py / n);
            let tol = 0.3 * si.0.hypot(si.1).min(sj.0.hypot(sj.1));
            let mut best: Option<(f64, usize)> = None;
            for (k, c) in cands.iter().enumerate() {
                if used[k] {
                    continue;
                }
                let d = (c.x - px).hypot(c.y - py);
                if d <= tol && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, k));
                }
            }
            if let Some((_, k)) = best
                && is_x_corner(img, cands[k].x, cands[k].y, si, sj)
            {
                grid.insert(cell, k);
                used[k] = true;
                added = true;
            }
        }
        if !added {
            break;
        }
    }
    grid
}

/// The grid in board order (module docs), or `None` where it is not a
/// complete `nx x ny` board with the squares' pattern.
fn oriented(grid: &Grid, cands: &[Candidate], img: &Image, nx: usize, ny: usize) -> Option<Vec<(f64, f64)>> {
    if grid.len() != nx * ny {
        return None;
    }
    let i0 = grid.keys().map(|c| c.0).min()?;
    let j0 = grid.keys().map(|c| c.1).min()?;
    let bw = (grid.keys().map(|c| c.0).max()? - i0 + 1) as usize;
    let transposed = if bw == nx {
        false
    } else if bw == ny {
        true
    } else {
        return None;
    };
    let mut c = vec![(0.0, 0.0); nx * ny];
    for (&(gi, gj), &k) in grid {
        let (a, b) = ((gi - i0) as usize, (gj - j0) as usize);
        let (i, j) = if transposed { (b, a) } else { (a, b) };
        if i >= nx || j >= ny {
            return None;
        }
        c[j * nx + i] = (cands[k].x, cands[k].y);
    }
    // Handedness: board x and y as image x and y (y down).
    let ea = (c[1].0 - c[0].0, c[1].1 - c[0].1);
    let eb = (c[nx].0 - c[0].0, c[nx].1 - c[0].1);
    if ea.0 * eb.1 - ea.1 * eb.0 < 0.0 {
        c = (0..nx * ny).map(|k| c[(ny - 1 - k / nx) * nx + k % nx]).collect();
    }
    // The squares between inner corners: cell (i, j) is board square
    // (i + 1, j + 1), dark where i + j is even.
    let cell = |c: &[(f64, f64)], i: usize, j: usize| {
        let p = [c[j * nx + i], c[j * nx + i + 1], c[(j + 1) * nx + i], c[(j + 1) * nx + i + 1]];
        img.bilinear(p.iter().map(|q| q.0).sum::<f64>() / 4.0, p.iter().map(|q| q.1).sum::<f64>() / 4.0)
    };
    let (mut even, mut odd) = (0.0, 0.0);
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            if (i + j) % 2 == 0 { even += cell(&c, i, j) } else { odd += cell(&c, i, j) }
        }
    }
    let cells = ((nx - 1) * (ny - 1)) as f64;
    let (even_n, odd_n) = ((cells / 2.0).ceil(), (cells / 2.0).floor().max(1.0));
    if even / even_n > odd / odd_n {
        c.reverse();
    }
    // Every square darker (brighter) than each neighbour, as the pattern
    // says.
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let v = cell(&c, i, j);
            let dark = (i + j) % 2 == 0;
            for (a, b) in [(i + 1, j), (i, j + 1)] {
                if a < nx - 1 && b < ny - 1 {
                    let w = cell(&c, a, b);
                    if (dark && v >= w) || (!dark && v <= w) {
                        return None;
                    }
                }
            }
        }
    }
    Some(c)
}

/// Sub-pixel corners by point symmetry: an x-corner looks the same turned
/// by 180 degrees about its centre at any perspective and under any
/// symmetric blur, so the corner is where `sum w(d) (I(q + d) - I(q - d))^2`
/// over a window of offsets `d` is least (Gauss-Newton, bilinear samples).
/// The window's radius is a third of the shortest grid step at the corner
/// (so that the far sides of the four squares stay out of it), 1.5 px at
/// least. A corner whose estimate leaves its start by more than 1 px, or a
/// quarter step, keeps its start.
fn refine(img: &Image, corners: &[(f64, f64)], nx: usize, ny: usize) -> Vec<(f64, f64)> {
    let (w, h) = (img.w as isize, img.h as isize);
    let mut gx = Image { w: img.w, h: img.h, px: vec![0.0; img.px.len()], offset: 0.0 };
    let mut gy = gx.clone();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            gx.px[i] = 0.5 * (img.at(x + 1, y) - img.at(x - 1, y));
            gy.px[i] = 0.5 * (img.at(x, y + 1) - img.at(x, y - 1));
        }
    }
    let mut out = Vec::with_capacity(corners.len());
    for (k, &start) in corners.iter().enumerate() {
        let (i, j) = (k % nx, k / nx);
        let mut step = f64::INFINITY;
        for (a, b) in [(i + 1, j), (i.wrapping_sub(1), j), (i, j + 1), (i, j.wrapping_sub(1))] {
            if a < nx && b < ny {
                let q = corners[b * nx + a];
                step = step.min((q.0 - start.0).hypot(q.1 - start.1));
            }
        }
        let radius = (step / 3.0).clamp(1.5, 6.0);
        // Offsets on a half-pixel lattice, one of each +-d pair.
        let n = (2.0 * radius).floor() as isize;
        let offsets: Vec<(f64, f64, f64)> = (-n..=n)
            .flat_map(|a| (0..=n).map(move |b| (a, b)))
            .filter(|&(a, b)| b > 0 || a > 0)
            .map(|(a, b)| (0.5 * a as f64, 0.5 * b as f64))
            .filter(|&(a, b)| a * a + b * b <= radius * radius)
            .map(|(a, b)| (a, b, (-(a * a + b * b) / (radius * radius)).exp()))
            .collect();
        // Unknowns: the corner and a relative shading gradient `g` (windows
        // of 3 px and more; the
        // vignetting and the fall-off with range make one bright square
        // brighter than its opposite: I(q + d) - I(q - d) = (g . d) (I(q + d)
        // + I(q - d)) for a multiplicative shading).
        let mut x = nalgebra::Vector4::new(start.0, start.1, 0.0, 0.0);
        for _ in 0..20 {
            let mut a = nalgebra::Matrix4::<f64>::zeros();
            let mut b = nalgebra::Vector4::<f64>::zeros();
            for &(dx, dy, wgt) in &offsets {
                let (p, m) = ((x[0] + dx, x[1] + dy), (x[0] - dx, x[1] - dy));
                let (ip, im) = (img.bilinear(p.0, p.1), img.bilinear(m.0, m.1));
                let (gpx, gpy, gmx, gmy) = (gx.bilinear(p.0, p.1), gy.bilinear(p.0, p.1), gx.bilinear(m.0, m.1), gy.bilinear(m.0, m.1));
                let sd = x[2] * dx + x[3] * dy;
                let r = ip - im - sd * (ip + im);
                let jac = nalgebra::Vector4::new(
                    (gpx - gmx) - sd * (gpx + gmx),
                    (gpy - gmy) - sd * (gpy + gmy),
                    -dx * (ip + im),
                    -dy * (ip + im),
                );
                a += wgt * jac * jac.transpose();
                b += wgt * r * jac;
            }
            // A window under 3 px holds too few pixels to tell the shading
            // from the corner's place: the shading stays 0 there.
            if radius < 3.0 {
                for k in 2..4 {
                    a.row_mut(k).fill(0.0);
                    a.column_mut(k).fill(0.0);
                    a[(k, k)] = 1.0;
                    b[k] = 0.0;
                }
            }
            let Some(delta) = a.cholesky().map(|c| c.solve(&b)) else { break };
            // At most a pixel per step: Gauss-Newton far from the corner
            // can overshoot.
            let len = delta[0].hypot(delta[1]);
            let scale = if len > 1.0 { 1.0 / len } else { 1.0 };
            x -= scale * delta;
            if len.is_nan() || len < 1e-4 {
                break;
            }
        }
        let q = (x[0], x[1]);
        let off = (q.0 - start.0).hypot(q.1 - start.1);
        out.push(if q.0.is_finite() && q.1.is_finite() && off <= 1.0_f64.min(0.25 * step) { q } else { start });
    }
    out
}
