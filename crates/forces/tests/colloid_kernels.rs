//! The colloid interactions as the kernels apply them, pair by pair against their formulas (MODEL.md "Pair
//! forces"): colloid–point DPD measured from the colloid surface, and the double layer plus lubrication between
//! colloids. Each pair force is antisymmetric, vanishes beyond its range, and its conservative part is −dU/dr.

use plugflow_core::{ExtendedLists, NeighborList, Particles, SimBox};
use plugflow_forces::contact::{ContactTable, compute_contacts};
use plugflow_forces::pair::{DoubleLayer, Dpd, Lubrication, solvent_viscosity};
use plugflow_forces::{Gather, PairForces, PairNoise, PairTable, SlotForces};

const R: f64 = 1.25;
const DT: f64 = 0.005;

/// Species 0: fluid point; 1: colloid.
fn tables(kt: f64) -> (PairTable, ContactTable) {
    let mut pairs = PairTable::new(2);
    pairs.set_dpd(0, 0, Dpd::new(25.0, 4.5, kt, 1.0), 0.0);
    pairs.set_dpd(0, 1, Dpd::new(12.5, 4.5, kt, 1.0), R);
    let mut contacts = ContactTable::new(2);
    contacts.set_double_layer(1, 1, DoubleLayer::new(25.0, 5.0, 1.0), 2.0 * R);
    let mu = solvent_viscosity(3.0, 4.5);
    contacts.set_lubrication(
        1,
        1,
        Lubrication::with_fluctuations(mu, R, R, 0.1, 0.01, kt),
        2.0 * R,
    );
    (pairs, contacts)
}

/// The force on each particle (by id) from the colloid lists alone: colloid–point DPD and colloid contacts.
fn colloid_forces(mut p: Particles, kt: f64) -> Vec<[f64; 3]> {
    let simbox = SimBox::new([10.0, 10.0, 10.0]).expect("box");
    let (pairs, contacts) = tables(kt);
    let ranges = vec![0.0, R + 1.0, R + 1.0, 2.0 * R + 1.0];
    let ext = ExtendedLists::new(&simbox, vec![0.0, R], ranges, 1.0, 0.3).expect("lists");
    let mut list = NeighborList::new(&simbox, 1.0, 0.3)
        .expect("list")
        .with_extended(ext);
    list.build(&simbox, &mut p);
    let ext = list.extended().expect("extended lists");
    let vel = p.vel.clone();
    let noise = PairNoise::for_step(5, 7);
    let mut dpd = PairForces::new();
    dpd.compute(&pairs, ext.with_points(), &p, &vel, noise, 1.0 / DT.sqrt());
    let mut contact = SlotForces::default();
    compute_contacts(
        &contacts,
        ext.between(),
        &p,
        &vel,
        noise,
        1.0 / DT.sqrt(),
        &mut contact,
    );
    let mut force: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; p.len()]);
    dpd.result()
        .gather(ext.with_points(), &mut force, Gather::Overwrite);
    contact.gather(ext.between(), &mut force, Gather::Add);
    let mut by_id = vec![[0.0; 3]; p.len()];
    for i in 0..p.len() {
        by_id[p.id[i] as usize] = [force[0][i], force[1][i], force[2][i]];
    }
    by_id
}

/// Two particles: id 0 of species `a` at `x0`, id 1 of species `b` at `x0 + (r, 0, 0)`, velocities along x.
fn pair(a: u16, b: u16, r: f64, v: [f64; 2]) -> Particles {
    let mut p = Particles::default();
    p.push(0, a, [3.0, 5.0, 5.0], [v[0], 0.0, 0.0]);
    p.push(1, b, [3.0 + r, 5.0, 5.0], [v[1], 0.0, 0.0]);
    p
}

#[test]
fn colloid_fluid_dpd_acts_from_the_colloid_surface() {
    // Conservative part only (kT = 0 silences the noise, zero velocities the friction): F = a·(1 − s) with
    // s = r − R, on the point along r̂ from the colloid, and exactly the opposite on the colloid.
    for (r, expected) in [
        (1.75, 12.5 * 0.5),
        (0.9, 12.5 * 1.35),
        (2.249, 12.5 * 0.001),
        (2.251, 0.0),
    ] {
        let f = colloid_forces(pair(1, 0, r, [0.0, 0.0]), 0.0);
        // The point (id 1) is at +x from the colloid: pushed to +x.
        assert!(
            (f[1][0] - expected).abs() < 1e-9,
            "r = {r}: {} vs {expected}",
            f[1][0]
        );
        assert_eq!(f[0][0], -f[1][0], "antisymmetric to the bit");
        assert_eq!([f[0][1], f[0][2]], [0.0, 0.0]);
    }
    // −dU/dr with U = (a/2)·(1 − s)²: by finite difference of the energy, the force found above.
    let u = |r: f64| 0.5 * 12.5 * (1.0 - (r - R)).max(0.0).powi(2);
    for r in [1.4, 1.8, 2.2] {
        let fd = -(u(r + 1e-6) - u(r - 1e-6)) / 2e-6;
        let f = colloid_forces(pair(1, 0, r, [0.0, 0.0]), 0.0);
        assert!((f[1][0] - fd).abs() < 1e-6, "r = {r}");
    }
}

#[test]
fn colloids_repel_by_the_double_layer_and_lubricate_within_the_activation_gap() {
    let mu = solvent_viscosity(3.0, 4.5);
    let pre = 6.0 * std::f64::consts::PI * mu * (0.5 * R).powi(2);
    for (h, v) in [
        (0.05, 0.3),
        (0.005, -0.2),
        (0.3, 0.5),
        (0.99, 0.1),
        // Either side of the range (h_c = 1), and in the list's skin beyond it (the list reaches h_c + 0.3),
        // where the kernel skips the evaluation: the force there must still be zero.
        (1.0 - 1e-12, 0.1),
        (1.0 + 1e-12, 0.1),
        (1.01, 0.1),
        (1.25, 0.1),
        (-0.05, 0.0),
    ] {
        // Colloid 1 at +x moving at v, colloid 0 at rest: r̂·v_ij (r̂ from 1 to 0 is −x, v_01 = −v) = v.
        let f = colloid_forces(pair(1, 1, 2.0 * R + h, [0.0, v]), 0.0);
        let dl = if h < 1.0 {
            25.0 * (-5.0 * h).exp()
        } else {
            0.0
        };
        let lub = if h < 0.125 {
            -pre / h.max(0.01) * v
        } else {
            0.0
        };
        let expected = dl + lub; // on colloid 0 along r̂ = −x
        assert!(
            (-f[0][0] - expected).abs() < 1e-9 * expected.abs().max(1.0),
            "h = {h}: {} vs {expected}",
            -f[0][0]
        );
        assert_eq!(f[1][0], -f[0][0], "antisymmetric to the bit");
    }
    // The conservative part is −dU/dr of U = (F0/κ)·(e^(−κh) − e^(−κh_c)).
    let u = |r: f64| DoubleLayer::new(25.0, 5.0, 1.0).energy(r - 2.0 * R);
    for h in [0.02, 0.2, 0.7] {
        let r = 2.0 * R + h;
        let fd = -(u(r + 1e-6) - u(r - 1e-6)) / 2e-6;
        let f = colloid_forces(pair(1, 1, r, [0.0, 0.0]), 0.0);
        assert!((f[1][0] - fd).abs() < 1e-5, "h = {h}: {} vs {fd}", f[1][0]);
    }
}

#[test]
fn the_lubrication_noise_is_pairwise_and_switches_off_with_the_friction() {
    // At kT = 1 and rest the force is the random part alone: equal and opposite, present inside the activation
    // gap, absent beyond it (where only the double layer acts).
    let inside = colloid_forces(pair(1, 1, 2.0 * R + 0.05, [0.0, 0.0]), 1.0);
    let dl = 25.0 * (-5.0f64 * 0.05).exp();
    assert_eq!(inside[0][0], -inside[1][0]);
    assert!((inside[1][0] - dl).abs() > 1e-6, "a random force acts");
    let outside = colloid_forces(pair(1, 1, 2.0 * R + 0.2, [0.0, 0.0]), 1.0);
    assert!(
        (outside[1][0] - 25.0 * (-1.0f64).exp()).abs() < 1e-12,
        "no noise beyond ξ_on"
    );
}
