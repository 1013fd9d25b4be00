//! Dense disordered packings of colloids, in a periodic box or between (rough) walls.
//!
//! Random sequential addition jams near φ ≈ 0.38, far below the suspensions of the paper (φ up to 0.625 of the
//! free volume). The packing is therefore made like a soft-sphere jamming protocol (O'Hern et al., Phys. Rev. E 68,
//! 011306 (2003)): the centres start uniformly at random in the region a centre may occupy (at least R from every
//! wall surface), and the overlap energy
//!
//!   E = ½ Σ_pairs (σ − r)²  for r < σ,   plus  ½ Σ_i (σ/2 − d_i)²  for a centre closer than σ/2 to a surface,
//!
//! with σ = 2R·(1 + margin), is minimised by FIRE (Bitzek et al., Phys. Rev. Lett. 97, 170201 (2006)) until no
//! overlap is left. Below random close packing (≈ 0.64 for monodisperse spheres, less against walls) the minimum
//! has E = 0 and is reached; the result keeps the disorder of the random start, which the bond-orientational order
//! Q6 (Steinhardt, Nelson & Ronchetti, Phys. Rev. B 28, 784 (1983)) measures: ≈ 0.57 for fcc, near 0 for a liquid
//! or a random packing. A φ that cannot be reached ends with an error after a bounded number of iterations.

use plugflow_core::SimBox;
use plugflow_core::channel::Channel;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The relative gap left between touching spheres, so that round-off in later use never turns a contact into an
/// overlap (walls get none; see `forces`).
const MARGIN: f64 = 1e-3;
/// Above this φ of the free volume, monodisperse spheres cannot be packed at random; asked for more, the
/// generator says so at once instead of iterating.
pub const PHI_LIMIT: f64 = 0.66;

/// What to pack.
#[derive(Clone, Debug)]
pub struct PackingRequest {
    pub simbox: SimBox,
    pub channel: Option<Channel>,
    pub radius: f64,
    pub count: usize,
    pub seed: u64,
    /// Upper bound on FIRE iterations before giving up.
    pub max_iterations: usize,
}

/// A packing and how it was reached (`packing.json` of a run directory holds all but the centres).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Packing {
    #[serde(skip)]
    pub centres: Vec<[f64; 3]>,
    pub count: usize,
    pub radius: f64,
    /// Wall time the packing took, in seconds.
    pub seconds: f64,
    /// Colloid volume over the free volume (the channel between the surfaces, or the box) and over the box.
    pub phi_free: f64,
    pub phi_box: f64,
    pub iterations: usize,
    /// Global bond-orientational order of the contact network (bonds shorter than 1.2 σ).
    pub q6: f64,
    /// Smallest surface-to-surface gap between two colloids, and between a colloid and a wall, over R.
    pub min_gap: f64,
    pub min_wall_gap: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PackingError {
    #[error(
        "φ = {phi:.3} of the free volume is above what random packings of equal spheres reach (≈ 0.64, and less \
         against walls; the generator stops at {PHI_LIMIT}): use fewer colloids"
    )]
    AboveRandomClosePacking { phi: f64 },
    #[error(
        "could not pack {count} colloids (φ = {phi:.3} of the free volume) without overlap in {iterations} \
         iterations (largest overlap left {overlap:.2e} R): the packing is jammed; use fewer colloids"
    )]
    Jammed {
        count: usize,
        phi: f64,
        iterations: usize,
        overlap: f64,
    },
    #[error(
        "the channel leaves no room for a colloid of radius {radius}: its narrowest gap is {gap}"
    )]
    NoRoom { radius: f64, gap: f64 },
}

/// The volume colloid centres may fill, and the free volume of the φ definition.
fn volumes(req: &PackingRequest) -> f64 {
    let [lx, ly, lz] = req.simbox.lengths();
    match &req.channel {
        None => lx * ly * lz,
        Some(c) => lx * lz * c.mean_gap(),
    }
}

/// Packs `req.count` colloids.
pub fn pack(req: &PackingRequest) -> Result<Packing, PackingError> {
    let started = std::time::Instant::now();
    let r = req.radius;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) * req.count as f64;
    let phi_free = volume / volumes(req);
    let phi_box = volume / req.simbox.volume();
    if phi_free > PHI_LIMIT {
        return Err(PackingError::AboveRandomClosePacking { phi: phi_free });
    }
    if let Some(c) = &req.channel
        && c.narrowest_gap() <= 2.0 * r
    {
        return Err(PackingError::NoRoom {
            radius: r,
            gap: c.narrowest_gap(),
        });
    }
    let sigma = 2.0 * r * (1.0 + MARGIN);
    let mut rng = ChaCha8Rng::seed_from_u64(req.seed ^ 0x7061_636b_696e_6700);
    let l = req.simbox.lengths();
    let mut x: Vec<[f64; 3]> = (0..req.count)
        .map(|_| {
            loop {
                let p = [0, 1, 2].map(|a| rng.random::<f64>() * l[a]);
                match &req.channel {
                    None => break p,
                    Some(c) => {
                        if c.in_channel(p[0], p[1]) && c.nearest(p[0], p[1]).distance >= r {
                            break p;
                        }
                    }
                }
            }
        })
        .collect();
    let mut fire = Fire::new(req.count);
    let mut overlap = f64::INFINITY;
    let mut iterations = 0;
    // A Verlet list of pairs within σ + skin, rebuilt when a centre has moved skin/2 since.
    let skin = 0.3 * sigma;
    let mut list = VerletPairs::build(req, &x, sigma + skin);
    while iterations < req.max_iterations {
        if list.stale(&x, 0.5 * skin) {
            list = VerletPairs::build(req, &x, sigma + skin);
        }
        let (f, worst) = forces(req, &x, &list.pairs, sigma);
        overlap = worst;
        if worst < 1e-9 * sigma {
            break;
        }
        fire.step(&mut x, &f);
        for p in x.iter_mut() {
            for a in 0..3 {
                let periodic = a != 1 || req.channel.is_none();
                if periodic {
                    p[a] = p[a].rem_euclid(l[a]);
                }
            }
        }
        iterations += 1;
    }
    if overlap >= 1e-9 * sigma {
        return Err(PackingError::Jammed {
            count: req.count,
            phi: phi_free,
            iterations,
            overlap: overlap / r,
        });
    }
    let (min_gap, min_wall_gap) = gaps(req, &x);
    Ok(Packing {
        q6: q6(req, &x, 1.2 * sigma),
        count: req.count,
        radius: r,
        seconds: started.elapsed().as_secs_f64(),
        centres: x,
        phi_free,
        phi_box,
        iterations,
        min_gap,
        min_wall_gap,
    })
}

/// Separation a − b under the minimum image along the periodic axes.
fn separation(req: &PackingRequest, a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    let l = req.simbox.lengths();
    std::array::from_fn(|k| {
        let d = a[k] - b[k];
        if k == 1 && req.channel.is_some() {
            d
        } else {
            d - l[k] * (d / l[k]).round()
        }
    })
}

/// Pairs closer than `reach`, found through a cell list (cells at least `reach` wide).
fn pairs_within(
    req: &PackingRequest,
    x: &[[f64; 3]],
    reach: f64,
) -> Vec<(usize, usize, [f64; 3], f64)> {
    let l = req.simbox.lengths();
    let n = l.map(|len| ((len / reach).floor() as usize).max(1));
    let cell_of = |p: &[f64; 3]| -> [usize; 3] {
        std::array::from_fn(|a| {
            (((p[a].rem_euclid(l[a])) / l[a] * n[a] as f64) as usize).min(n[a] - 1)
        })
    };
    let index = |c: [usize; 3]| (c[0] * n[1] + c[1]) * n[2] + c[2];
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); n[0] * n[1] * n[2]];
    for (i, p) in x.iter().enumerate() {
        cells[index(cell_of(p))].push(i);
    }
    let mut out = Vec::new();
    for (i, p) in x.iter().enumerate() {
        let c = cell_of(p);
        let mut seen = Vec::new();
        for dx in -1i64..=1 {
            for dy in -1i64..=1 {
                for dz in -1i64..=1 {
                    let d = [dx, dy, dz];
                    let nc: [usize; 3] = std::array::from_fn(|a| {
                        (c[a] as i64 + d[a]).rem_euclid(n[a] as i64) as usize
                    });
                    let k = index(nc);
                    // Small grids wrap onto the same cell more than once.
                    if seen.contains(&k) {
                        continue;
                    }
                    seen.push(k);
                    for &j in &cells[k] {
                        if j <= i {
                            continue;
                        }
                        let s = separation(req, p, &x[j]);
                        let r2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
                        if r2 < reach * reach {
                            out.push((i, j, s, r2.sqrt()));
                        }
                    }
                }
            }
        }
    }
    out
}

/// Candidate pairs and the positions they were found at.
struct VerletPairs {
    pairs: Vec<(usize, usize)>,
    at: Vec<[f64; 3]>,
}

impl VerletPairs {
    fn build(req: &PackingRequest, x: &[[f64; 3]], reach: f64) -> Self {
        Self {
            pairs: pairs_within(req, x, reach)
                .into_iter()
                .map(|(i, j, ..)| (i, j))
                .collect(),
            at: x.to_vec(),
        }
    }

    /// True when some centre has moved more than `limit` (positions are compared unwrapped only within a
    /// periodic step, so a wrap counts as a large move and triggers a harmless rebuild).
    fn stale(&self, x: &[[f64; 3]], limit: f64) -> bool {
        x.iter().zip(&self.at).any(|(p, q)| {
            let d2: f64 = (0..3).map(|a| (p[a] - q[a]).powi(2)).sum();
            d2 > limit * limit
        })
    }
}

/// Forces of the overlap energy over the candidate `pairs`, and the largest overlap.
fn forces(
    req: &PackingRequest,
    x: &[[f64; 3]],
    pairs: &[(usize, usize)],
    sigma: f64,
) -> (Vec<[f64; 3]>, f64) {
    let mut f = vec![[0.0; 3]; x.len()];
    let mut worst: f64 = 0.0;
    // Walls get no margin: the bounce-back allows a centre exactly R from a surface, and a square well of
    // λ = 4·σ_c = 5 is exactly one diameter wide, so a colloid in it touches both flanks.
    let contact = req.radius;
    for &(i, j) in pairs {
        let s = separation(req, &x[i], &x[j]);
        let r2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        if r2 >= sigma * sigma {
            continue;
        }
        let r = r2.sqrt();
        let overlap = sigma - r;
        worst = worst.max(overlap);
        let scale = overlap / r.max(1e-12);
        for a in 0..3 {
            f[i][a] += scale * s[a];
            f[j][a] -= scale * s[a];
        }
    }
    if let Some(c) = &req.channel {
        // Only centres between a wall and the ridge tops (plus a radius) can touch a surface.
        let (lo, hi) = (c.ridge_top() + contact, c.ly - c.ridge_top() - contact);
        for (i, p) in x.iter().enumerate() {
            if p[1] > lo && p[1] < hi {
                continue;
            }
            let inside = !c.in_channel(p[0], p[1]);
            if inside {
                // A centre pushed into a wall is pushed back out along the line to its nearest surface point.
                let near = c.nearest(p[0], p[1]);
                let overlap = contact + near.distance;
                worst = worst.max(overlap);
                let (ex, ey) = (near.point[0] - p[0], near.point[1] - p[1]);
                let len = (ex * ex + ey * ey).sqrt().max(1e-12);
                f[i][0] += overlap * ex / len;
                f[i][1] += overlap * ey / len;
                continue;
            }
            // One overlap term per face in reach, so that a sphere in a concave corner (the foot of a sawtooth's
            // drop, a square well's bottom corners, a sinusoid trough narrower than the sphere) feels every face
            // it touches; with the nearest face alone the force flips between faces and FIRE never settles.
            for near in c.points_within(p[0], p[1], contact) {
                let overlap = contact - near.distance;
                worst = worst.max(overlap);
                let (ex, ey) = (p[0] - near.point[0], p[1] - near.point[1]);
                let len = (ex * ex + ey * ey).sqrt();
                let (nx, ny) = if len > 1e-12 {
                    (ex / len, ey / len)
                } else {
                    (0.0, if p[1] < 0.5 * c.ly { 1.0 } else { -1.0 })
                };
                f[i][0] += overlap * nx;
                f[i][1] += overlap * ny;
            }
        }
    }
    (f, worst)
}

/// Smallest colloid–colloid and colloid–wall surface gaps, over R.
fn gaps(req: &PackingRequest, x: &[[f64; 3]]) -> (f64, f64) {
    let r = req.radius;
    let pair = pairs_within(req, x, 4.0 * r)
        .into_iter()
        .map(|(.., d)| (d - 2.0 * r) / r)
        .fold(f64::INFINITY, f64::min);
    let wall = match &req.channel {
        None => f64::INFINITY,
        Some(c) => x
            .iter()
            .map(|p| (c.nearest(p[0], p[1]).distance - r) / r)
            .fold(f64::INFINITY, f64::min),
    };
    (pair, wall)
}

/// FIRE minimiser state (standard parameters of Bitzek et al.).
struct Fire {
    v: Vec<[f64; 3]>,
    dt: f64,
    alpha: f64,
    positive: usize,
}

impl Fire {
    /// Larger steps (0.5) leave the minimiser oscillating near jamming (measured: 0.9 % overlap after 200 000).
    const DT_MAX: f64 = 0.2;

    fn new(n: usize) -> Self {
        Self {
            v: vec![[0.0; 3]; n],
            dt: 0.1,
            alpha: 0.1,
            positive: 0,
        }
    }

    fn step(&mut self, x: &mut [[f64; 3]], f: &[[f64; 3]]) {
        let dot = |a: &[[f64; 3]], b: &[[f64; 3]]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(p, q)| p[0] * q[0] + p[1] * q[1] + p[2] * q[2])
                .sum()
        };
        let power = dot(f, &self.v);
        let (vn, fn_) = (dot(&self.v, &self.v).sqrt(), dot(f, f).sqrt());
        if power > 0.0 {
            for (v, g) in self.v.iter_mut().zip(f) {
                for a in 0..3 {
                    v[a] = (1.0 - self.alpha) * v[a] + self.alpha * vn * g[a] / fn_.max(1e-300);
                }
            }
            self.positive += 1;
            if self.positive > 5 {
                self.dt = (self.dt * 1.1).min(Self::DT_MAX);
                self.alpha *= 0.99;
            }
        } else {
            self.positive = 0;
            self.dt *= 0.5;
            self.alpha = 0.1;
            self.v.iter_mut().for_each(|v| *v = [0.0; 3]);
        }
        // Semi-implicit Euler with unit masses.
        for ((p, v), g) in x.iter_mut().zip(self.v.iter_mut()).zip(f) {
            for a in 0..3 {
                v[a] += self.dt * g[a];
                p[a] += self.dt * v[a];
            }
        }
    }
}

/// Global Q6 over bonds shorter than `bond`: sqrt(4π/13 · Σ_m |⟨Y_6m(r̂)⟩_bonds|²).
pub fn q6(req: &PackingRequest, x: &[[f64; 3]], bond: f64) -> f64 {
    let bonds = pairs_within(req, x, bond);
    if bonds.is_empty() {
        return 0.0;
    }
    let mut sum = [(0.0f64, 0.0f64); 7];
    for (.., s, r) in &bonds {
        let cos_t = s[2] / r;
        let phi = s[1].atan2(s[0]);
        for (m, acc) in sum.iter_mut().enumerate() {
            let y = ylm6(m, cos_t);
            acc.0 += y * (m as f64 * phi).cos();
            acc.1 += y * (m as f64 * phi).sin();
        }
    }
    let n = bonds.len() as f64;
    // m and −m contribute equally (|Y_6,−m| = |Y_6m|); m = 0 once.
    let total: f64 = sum
        .iter()
        .enumerate()
        .map(|(m, (re, im))| {
            let w = if m == 0 { 1.0 } else { 2.0 };
            w * ((re / n).powi(2) + (im / n).powi(2))
        })
        .sum();
    (4.0 * std::f64::consts::PI / 13.0 * total).sqrt()
}

/// The θ part of Y_6m, N_6m · P_6^m(cos θ), for m ≥ 0.
fn ylm6(m: usize, x: f64) -> f64 {
    // P_l^m by the standard upward recursion in l from P_m^m.
    let s = (1.0 - x * x).max(0.0).sqrt();
    let mut pmm = 1.0;
    for k in 1..=m {
        pmm *= -((2 * k - 1) as f64) * s;
    }
    let p = if m == 6 {
        pmm
    } else {
        let mut p_prev = pmm;
        let mut p = x * (2 * m + 1) as f64 * pmm;
        for l in (m + 2)..=6 {
            let next = (x * (2 * l - 1) as f64 * p - (l + m - 1) as f64 * p_prev) / (l - m) as f64;
            p_prev = p;
            p = next;
        }
        p
    };
    let fact = |k: usize| (1..=k).map(|v| v as f64).product::<f64>();
    let norm = (13.0 / (4.0 * std::f64::consts::PI) * fact(6 - m) / fact(6 + m)).sqrt();
    norm * p
}

#[cfg(test)]
mod tests {
    use super::*;
    use plugflow_core::channel::Topology;

    /// The paper's 12 × 50 × 12 channel (L_x as given); rough walls of A = 2σ_c = 2.5 and λ = 5.
    fn paper_channel(topology: Topology, lx: f64) -> PackingRequest {
        let rough = topology != Topology::Planar;
        PackingRequest {
            simbox: SimBox::new([lx, 50.0, 12.0]).expect("box"),
            channel: Some(Channel {
                topology,
                amplitude: if rough { 2.5 } else { 0.0 },
                wavelength: if rough { 5.0 } else { lx },
                thickness: 1.0,
                ly: 50.0,
            }),
            radius: 1.25,
            count: 528,
            seed: 3,
            max_iterations: 200_000,
        }
    }

    #[test]
    fn the_papers_528_colloids_pack_without_overlap_and_without_order() {
        let start = std::time::Instant::now();
        let p = pack(&paper_channel(Topology::Planar, 12.0)).expect("packing");
        eprintln!(
            "528 colloids: φ_free {:.4}, φ_box {:.4}, {} iterations, Q6 {:.3}, gaps {:.2e} / {:.2e}, {:.2} s",
            p.phi_free,
            p.phi_box,
            p.iterations,
            p.q6,
            p.min_gap,
            p.min_wall_gap,
            start.elapsed().as_secs_f64()
        );
        assert!((p.phi_box - 0.60).abs() < 1e-3 && (p.phi_free - 0.625).abs() < 1e-3);
        assert!(
            p.min_gap > 0.0 && p.min_wall_gap > -crate::walls::CONTACT_TOLERANCE,
            "overlap left"
        );
        // fcc gives 0.57; a random packing of 528 spheres (≈ 3 000 bonds) gives a few hundredths.
        assert!(p.q6 < 0.15, "Q6 = {}: ordered", p.q6);
    }

    /// Packs `phi` of the free volume of `req`'s channel; panics with the reason if it cannot.
    fn pack_fraction(mut req: PackingRequest, phi: f64, what: &str) -> Packing {
        let [lx, _, lz] = req.simbox.lengths();
        let v = lx * lz * req.channel.expect("walls").mean_gap();
        req.count =
            (phi * v / (4.0 / 3.0 * std::f64::consts::PI * 1.25f64.powi(3))).round() as usize;
        let p = pack(&req).unwrap_or_else(|e| panic!("{what}: {e}"));
        eprintln!(
            "{what}: {} colloids, φ_free {:.4}, φ_box {:.4}, {} iterations, Q6 {:.3}, {:.2} s",
            req.count, p.phi_free, p.phi_box, p.iterations, p.q6, p.seconds
        );
        assert!(
            p.min_gap > 0.0 && p.min_wall_gap > -crate::walls::CONTACT_TOLERANCE,
            "{what}: overlap left ({:e} R to a wall)",
            p.min_wall_gap
        );
        assert!(p.q6 < 0.15, "{what}: Q6 = {}: ordered", p.q6);
        assert!(p.seconds < 60.0, "{what}: took {:.1} s", p.seconds);
        p
    }

    #[test]
    fn the_planar_channel_packs_to_phi_free_0_60() {
        let p = pack_fraction(
            paper_channel(Topology::Planar, 12.0),
            0.60,
            "planar φ_free 0.60",
        );
        assert!((p.phi_free - 0.60).abs() < 2e-3);
    }

    #[test]
    fn rough_channels_pack_to_phi_free_0_60() {
        // The paper's rough walls: A = 2σ_c = 2.5, λ = 2σ_c = 2.5 (L_x = 12.5) and λ = 4σ_c = 5 (L_x = 10).
        // Square wells of λ = 2.5 are 1.25 wide, narrower than a colloid: their volume counts as free but no
        // colloid can use it, so φ_free = 0.60 there is φ ≈ 0.635 of the volume centres can reach, and jams
        // (a clear error after the iteration budget); that channel is packed to 0.55.
        for t in [Topology::Sinusoid, Topology::Sawtooth, Topology::Square] {
            for (lambda, lx) in [(2.5, 12.5), (5.0, 10.0)] {
                let mut req = paper_channel(t, lx);
                if let Some(c) = &mut req.channel {
                    c.wavelength = lambda;
                }
                let phi = if t == Topology::Square && lambda == 2.5 {
                    0.55
                } else {
                    0.60
                };
                pack_fraction(req, phi, &format!("{t:?} λ = {lambda}"));
            }
        }
    }

    #[test]
    fn an_unreachable_fraction_is_a_clear_error() {
        let mut req = paper_channel(Topology::Planar, 12.0);
        req.count = 600; // φ_free = 0.71
        let err = pack(&req).expect_err("too dense");
        assert!(
            matches!(err, PackingError::AboveRandomClosePacking { .. }),
            "{err}"
        );
        // Near jamming with a small iteration budget: an error, not a hang.
        req.count = 550;
        req.max_iterations = 50;
        let err = pack(&req).expect_err("jammed");
        assert!(err.to_string().contains("without overlap"), "{err}");
    }

    #[test]
    fn q6_tells_a_crystal_from_a_random_packing() {
        // An fcc crystal: Q6 = 0.5745 (Steinhardt et al. 1983).
        let a = 2.0 * 1.25 * std::f64::consts::SQRT_2 * 1.001;
        let cells = 4;
        let mut x = Vec::new();
        for i in 0..cells {
            for j in 0..cells {
                for k in 0..cells {
                    for b in [
                        [0.0, 0.0, 0.0],
                        [0.5, 0.5, 0.0],
                        [0.5, 0.0, 0.5],
                        [0.0, 0.5, 0.5],
                    ] {
                        x.push([
                            (i as f64 + b[0]) * a,
                            (j as f64 + b[1]) * a,
                            (k as f64 + b[2]) * a,
                        ]);
                    }
                }
            }
        }
        let l = cells as f64 * a;
        let req = PackingRequest {
            simbox: SimBox::new([l, l, l]).expect("box"),
            channel: None,
            radius: 1.25,
            count: x.len(),
            seed: 1,
            max_iterations: 1,
        };
        let q = q6(&req, &x, 1.2 * 2.5);
        assert!((q - 0.5745).abs() < 2e-3, "fcc Q6 = {q}");
    }
}
