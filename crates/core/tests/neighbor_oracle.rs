//! The cell-list Verlet half list against a brute-force oracle: every pair within reach, across periodic images,
//! exactly once, and hand-made pairs a hair inside and outside the cutoff.

use std::collections::BTreeSet;

use plugflow_core::{ExtendedLists, NeighborList, PairSlots, Particles, SimBox};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_particles(simbox: &SimBox, n: usize, seed: u64) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let l = simbox.lengths();
    let mut p = Particles::with_capacity(n);
    for k in 0..n {
        let pos = [0, 1, 2].map(|a| rng.random::<f64>() * l[a]);
        p.push(k as u32, 0, pos, [0.0; 3]);
    }
    p
}

/// Unordered id pairs closer than `reach`, by checking all N²/2 pairs with the minimum image.
fn brute_force(simbox: &SimBox, p: &Particles, reach: f64) -> BTreeSet<(u32, u32)> {
    let mut out = BTreeSet::new();
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let d2: f64 = (0..3)
                .map(|a| simbox.minimum_image(p.pos[a][i] - p.pos[a][j], a).powi(2))
                .sum();
            if d2 < reach * reach {
                out.insert((p.id[i].min(p.id[j]), p.id[i].max(p.id[j])));
            }
        }
    }
    out
}

/// The list's pairs as unordered id pairs; panics on a pair listed twice.
fn listed(list: &NeighborList, p: &Particles) -> BTreeSet<(u32, u32)> {
    let mut out = BTreeSet::new();
    for i in 0..p.len() {
        for &j in list.row(i) {
            let key = (p.id[i].min(p.id[j as usize]), p.id[i].max(p.id[j as usize]));
            assert!(out.insert(key), "pair {key:?} listed twice");
        }
    }
    out
}

#[test]
fn half_list_matches_brute_force_across_periodic_images() {
    for (lengths, cutoff, skin, n, seed) in [
        ([8.0, 9.0, 10.0], 1.0, 0.3, 2000, 1),
        ([3.9, 12.0, 4.0], 1.0, 0.3, 600, 2),
        ([7.0, 7.0, 7.0], 2.25, 0.0, 900, 3),
    ] {
        let simbox = SimBox::new(lengths).unwrap();
        let mut p = random_particles(&simbox, n, seed);
        let mut list = NeighborList::new(&simbox, cutoff, skin).unwrap();
        list.build(&simbox, &mut p);
        let expected = brute_force(&simbox, &p, cutoff + skin);
        assert_eq!(listed(&list, &p), expected, "box {lengths:?}");
        // Each slot's stored image gives the minimum-image separation, also after particles drift past a face.
        for i in 0..p.len() {
            for a in 0..3 {
                p.pos[a][i] += 0.49 * skin * if i % 2 == 0 { 1.0 } else { -1.0 } / 3f64.sqrt();
            }
        }
        for i in 0..p.len() {
            for k in list.row_range(i) {
                let j = list.row(i)[k - list.row_range(i).start] as usize;
                let d = list.separation(&p, i, k);
                for a in 0..3 {
                    let mi = simbox.minimum_image(p.pos[a][i] - p.pos[a][j], a);
                    assert!((d[a] - mi).abs() < 1e-12, "slot {k}: {} vs {mi}", d[a]);
                }
            }
        }
        assert_eq!(list.pairs(), expected.len());
    }
}

#[test]
fn pairs_a_hair_inside_the_cutoff_are_found_and_a_hair_outside_are_not() {
    let simbox = SimBox::new([14.0, 15.0, 16.0]).unwrap();
    let rc = 1.0;
    let mut p = Particles::default();
    let mut expected = BTreeSet::new();
    let mut id = 0u32;
    // Each pair straddles a periodic boundary: along one axis, across an edge (two axes), or through the corner
    // (all three; only one such pair fits, since the eight corners are one point of the periodic box).
    let cases: [([f64; 3], f64, bool); 10] = [
        ([1.0, 0.0, 0.0], 1.0 - 1e-4, true),
        ([1.0, 0.0, 0.0], 1.0 + 1e-4, false),
        ([0.0, 1.0, 0.0], 1.0 - 1e-4, true),
        ([0.0, 1.0, 0.0], 1.0 + 1e-4, false),
        ([0.0, 0.0, 1.0], 1.0 - 1e-4, true),
        ([0.0, 0.0, 1.0], 1.0 + 1e-4, false),
        ([1.0, 1.0, 0.0], 1.0 - 1e-4, true),
        ([1.0, 1.0, 0.0], 1.0 + 1e-4, false),
        ([1.0, 1.0, 1.0], 1.0 - 1e-4, true),
        ([1.0, 0.0, 1.0], 1.0 + 1e-4, false),
    ];
    for (k, (dir, factor, inside)) in cases.iter().enumerate() {
        let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt();
        let d = rc * factor;
        // Anchor just inside the low faces the pair crosses; along the other axes, space the pairs apart.
        let mut a = [0.2; 3];
        for ax in 0..3 {
            if dir[ax] == 0.0 {
                a[ax] = 1.5 + 2.5 * (k / 2) as f64 + if *inside { 0.0 } else { 1.25 };
            }
        }
        let b = [0, 1, 2].map(|ax| simbox.wrap_far(a[ax] - d * dir[ax] / norm, ax));
        p.push(id, 0, a, [0.0; 3]);
        p.push(id + 1, 0, b, [0.0; 3]);
        if *inside {
            expected.insert((id, id + 1));
        }
        id += 2;
    }
    let mut list = NeighborList::new(&simbox, rc, 0.0).unwrap();
    list.build(&simbox, &mut p);
    // The oracle agrees on the hand-made set (guards the test's own geometry)...
    assert_eq!(brute_force(&simbox, &p, rc), expected);
    // ...and so does the list.
    assert_eq!(listed(&list, &p), expected);
}

#[test]
fn incoming_index_is_the_transpose_of_the_rows() {
    let simbox = SimBox::new([6.0, 6.0, 6.0]).unwrap();
    let mut p = random_particles(&simbox, 500, 7);
    let mut list = NeighborList::new(&simbox, 1.0, 0.4).unwrap();
    list.build(&simbox, &mut p);
    let mut seen = 0;
    for j in 0..p.len() {
        let inc = list.incoming(j);
        assert!(
            inc.windows(2).all(|w| w[0] < w[1]),
            "incoming slots are in increasing order"
        );
        for &k in inc {
            let (start, nbrs) = list.raw_rows();
            assert_eq!(nbrs[k as usize] as usize, j);
            assert!(start.len() == p.len() + 1);
            seen += 1;
        }
    }
    assert_eq!(seen, list.pairs());
}

#[test]
fn rebuild_is_triggered_by_half_the_skin() {
    let simbox = SimBox::new([6.0, 6.0, 6.0]).unwrap();
    let mut p = random_particles(&simbox, 300, 9);
    let skin = 0.4;
    let mut list = NeighborList::new(&simbox, 1.0, skin).unwrap();
    assert!(list.needs_rebuild(&p));
    list.build(&simbox, &mut p);
    assert!(!list.needs_rebuild(&p));
    // Move one particle just under, then just over, half the skin (positions are not wrapped between builds).
    let x0 = p.pos[0][17];
    p.pos[0][17] = x0 - 0.199;
    assert!(!list.needs_rebuild(&p));
    p.pos[0][17] = x0 - 0.201;
    assert!(list.needs_rebuild(&p));
}

#[test]
fn build_sorts_particles_by_cell_and_keeps_ids() {
    let simbox = SimBox::new([6.0, 6.0, 6.0]).unwrap();
    let mut p = random_particles(&simbox, 300, 11);
    let mut list = NeighborList::new(&simbox, 1.0, 0.3).unwrap();
    list.build(&simbox, &mut p);
    let mut ids = p.id.clone();
    ids.sort();
    assert_eq!(ids, (0..300).collect::<Vec<u32>>());
}

/// The slots of `slots` as unordered id pairs; panics on a pair listed twice or a stored image that is not the
/// minimum image.
fn slot_pairs(slots: &PairSlots, simbox: &SimBox, p: &Particles) -> BTreeSet<(u32, u32)> {
    let mut out = BTreeSet::new();
    for i in 0..p.len() {
        for (k, &j) in slots.row_range(i).zip(slots.row(i)) {
            let j = j as usize;
            let key = (p.id[i].min(p.id[j]), p.id[i].max(p.id[j]));
            assert!(out.insert(key), "pair {key:?} listed twice");
            let d = slots.separation(p, i, k);
            for a in 0..3 {
                let mi = simbox.minimum_image(p.pos[a][i] - p.pos[a][j], a);
                assert!((d[a] - mi).abs() < 1e-12, "slot {k}: {} vs {mi}", d[a]);
            }
        }
    }
    out
}

#[test]
fn colloids_are_paired_by_their_own_lists_at_their_own_ranges() {
    // Species 0: points; 1: colloids of R = 1.25. Point–colloid range R + 1 = 2.25, colloid–colloid 2R + 1 = 3.5.
    let simbox = SimBox::new([12.0, 11.0, 13.0]).unwrap();
    let mut p = random_particles(&simbox, 1500, 21);
    for i in 0..p.len() {
        if i % 10 == 0 {
            p.species[i] = 1;
        }
    }
    let (cutoff, skin) = (1.0, 0.3);
    let range = vec![0.0, 2.25, 2.25, 3.5];
    let ext = ExtendedLists::new(&simbox, vec![0.0, 1.25], range, cutoff, skin).unwrap();
    let mut list = NeighborList::new(&simbox, cutoff, skin)
        .unwrap()
        .with_extended(ext);
    list.build(&simbox, &mut p);
    let within = |reach: f64, wanted: fn(u16, u16) -> bool| -> BTreeSet<(u32, u32)> {
        let all = brute_force(&simbox, &p, reach);
        let species: std::collections::HashMap<u32, u16> =
            p.id.iter()
                .copied()
                .zip(p.species.iter().copied())
                .collect();
        all.into_iter()
            .filter(|(a, b)| wanted(species[a], species[b]))
            .collect()
    };
    let ext = list.extended().expect("extended lists");
    assert_eq!(
        listed(&list, &p),
        within(cutoff + skin, |a, b| a == 0 && b == 0),
        "the point list holds point pairs only"
    );
    assert_eq!(
        slot_pairs(ext.with_points(), &simbox, &p),
        within(2.25 + skin, |a, b| a != b),
        "colloid–point pairs within R + r_c + skin"
    );
    assert_eq!(
        slot_pairs(ext.between(), &simbox, &p),
        within(3.5 + skin, |a, b| a == 1 && b == 1),
        "colloid pairs within 2R + h_c + skin"
    );
    // Rows of the colloid–point list belong to colloids.
    for i in 0..p.len() {
        if p.species[i] == 0 {
            assert!(ext.with_points().row(i).is_empty());
        }
    }
}

/// The colloid–point list with point species at different reaches: species 0 and 2 reached at R + r_c, species 3
/// at a shorter 1.9 (so that every candidate is tested again at its own species' reach), species 4 not at all.
/// Without species 3 the list takes the build's other path (the role mask alone); both must match the oracle,
/// and each row must be in increasing neighbour index (the order the gather and the bits depend on).
#[test]
fn colloid_point_pairs_follow_each_point_species_reach() {
    let simbox = SimBox::new([12.0, 11.0, 13.0]).unwrap();
    let (cutoff, skin) = (1.0, 0.3);
    // Species 1: colloids of R = 1.25.
    let radius = vec![0.0, 1.25, 0.0, 0.0, 0.0];
    for with_nearer in [true, false] {
        let mut p = random_particles(&simbox, 2000, 33);
        for i in 0..p.len() {
            p.species[i] = match i % 10 {
                0 => 1,
                1 | 2 => 2,
                3 if with_nearer => 3,
                4 => 4,
                _ => 0,
            };
        }
        let n = radius.len();
        let mut range = vec![0.0; n * n];
        for (b, r) in [
            (0, 2.25),
            (2, 2.25),
            (3, if with_nearer { 1.9 } else { 0.0 }),
        ] {
            range[n + b] = r;
            range[b * n + 1] = r;
        }
        range[n + 1] = 3.5;
        let ext = ExtendedLists::new(&simbox, radius.clone(), range.clone(), cutoff, skin).unwrap();
        let mut list = NeighborList::new(&simbox, cutoff, skin)
            .unwrap()
            .with_extended(ext);
        list.build(&simbox, &mut p);
        let species: std::collections::HashMap<u32, u16> =
            p.id.iter()
                .copied()
                .zip(p.species.iter().copied())
                .collect();
        let mut want = BTreeSet::new();
        for (point, reach) in [(0u16, 2.25), (2, 2.25), (3, 1.9)] {
            if point == 3 && !with_nearer {
                continue;
            }
            want.extend(
                brute_force(&simbox, &p, reach + skin)
                    .into_iter()
                    .filter(|(a, b)| {
                        let (sa, sb) = (species[a], species[b]);
                        (sa == 1 && sb == point) || (sb == 1 && sa == point)
                    }),
            );
        }
        let ext = list.extended().expect("extended lists");
        assert_eq!(
            slot_pairs(ext.with_points(), &simbox, &p),
            want,
            "colloid–point pairs at each species' reach (species 3 present: {with_nearer})"
        );
        for i in 0..p.len() {
            assert!(ext.with_points().row(i).is_sorted(), "row {i} out of order");
        }
    }
}

#[test]
fn a_box_too_small_for_the_colloid_range_is_refused() {
    // 3.5 + 0.3 must stay below half of every length, so that a pair has one image only.
    let simbox = SimBox::new([7.0, 12.0, 12.0]).unwrap();
    let err = ExtendedLists::new(
        &simbox,
        vec![0.0, 1.25],
        vec![0.0, 2.25, 2.25, 3.5],
        1.0,
        0.3,
    )
    .expect_err("too small");
    assert!(err.to_string().contains("along x"), "{err}");
}

/// The pruned list (`NeighborList::with_pruning`): after a prune it holds exactly the outer list's pairs closer
/// than cutoff + b_i + b_j, in the outer list's order (a subsequence of its rows and of its incoming index); a
/// particle moved within its own allowance leaves every pair within the cutoff listed and asks for no prune, one
/// moved past it asks for one.
#[test]
fn the_pruned_list_holds_every_pair_within_the_cutoff_until_an_allowance_is_used_up() {
    let simbox = SimBox::new([7.0, 6.0, 6.5]).unwrap();
    let mut p = random_particles(&simbox, 700, 21);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for a in 0..3 {
        for v in p.vel[a].iter_mut() {
            *v = rng.random_range(-2.0..2.0);
        }
    }
    let (cutoff, skin, prune_skin, horizon) = (1.0, 0.3, 0.04, 0.02);
    let mut list = NeighborList::new(&simbox, cutoff, skin)
        .unwrap()
        .with_pruning(prune_skin, horizon)
        .unwrap();
    list.build(&simbox, &mut p);
    assert_eq!(list.prunes(), 1, "a build prunes");
    let allowance: Vec<f64> = (0..p.len())
        .map(|i| {
            let v2: f64 = (0..3).map(|a| p.vel[a][i].powi(2)).sum();
            0.5 * prune_skin + horizon * v2.sqrt()
        })
        .collect();
    let sep = |slots: &PairSlots, i: usize, k: usize| {
        let d = slots.separation(&p, i, k);
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    };
    // Exactly the outer pairs within their reach, in the outer order.
    let outer = list.outer();
    let inner: &PairSlots = &list;
    let mut kept = 0;
    for i in 0..p.len() {
        let expected: Vec<u32> = outer
            .row_range(i)
            .filter(|&k| {
                let j = outer.row(i)[k - outer.row_range(i).start] as usize;
                sep(outer, i, k) < cutoff + allowance[i] + allowance[j]
            })
            .map(|k| outer.row(i)[k - outer.row_range(i).start])
            .collect();
        assert_eq!(inner.row(i), &expected[..], "row {i}");
        kept += expected.len();
        // The incoming index: the inner slots whose neighbour is i, increasing, each pointing at i.
        let incoming = inner.incoming(i);
        assert!(incoming.windows(2).all(|w| w[0] < w[1]));
        let (_, nbrs) = inner.raw_rows();
        assert!(incoming.iter().all(|&k| nbrs[k as usize] as usize == i));
    }
    assert_eq!(kept, inner.pairs());
    assert!(
        inner.pairs() < outer.pairs() * 3 / 4,
        "{} of {} pairs kept: the prune removes the skin's pairs",
        inner.pairs(),
        outer.pairs()
    );
    // Every particle moved by 0.99 of its allowance (alternating directions): nothing within the cutoff is
    // missing, and no prune is due.
    let before = p.pos.clone();
    for i in 0..p.len() {
        let step = 0.99 * allowance[i] / 3f64.sqrt() * if i % 2 == 0 { 1.0 } else { -1.0 };
        for a in 0..3 {
            p.pos[a][i] += step;
        }
    }
    assert!(!list.needs_rebuild(&p) && !list.needs_prune(&p));
    let within = brute_force(&simbox, &p, cutoff);
    let listed_now = slot_pairs(&list, &simbox, &p);
    assert!(
        within.is_subset(&listed_now),
        "{} pairs within the cutoff missing from the pruned list",
        within.difference(&listed_now).count()
    );
    // One particle past its allowance (but within the outer skin): a prune is due, no build.
    p.pos = before;
    let slow = (0..p.len())
        .min_by(|&a, &b| allowance[a].total_cmp(&allowance[b]))
        .unwrap();
    p.pos[0][slow] += 1.01 * allowance[slow];
    assert!(!list.needs_rebuild(&p) && list.needs_prune(&p));
    list.prune(&p);
    assert_eq!(list.prunes(), 2);
    assert!(!list.needs_prune(&p));
}

#[test]
fn a_prune_skin_must_be_positive_and_below_the_skin() {
    let simbox = SimBox::new([6.0, 6.0, 6.0]).unwrap();
    for bad in [0.0, -0.1, 0.3, 0.5, f64::NAN] {
        let err = NeighborList::new(&simbox, 1.0, 0.3)
            .unwrap()
            .with_pruning(bad, 0.01)
            .unwrap_err();
        assert!(err.to_string().contains("prune skin"), "{bad}: {err}");
    }
    let err = NeighborList::new(&simbox, 1.0, 0.3)
        .unwrap()
        .with_pruning(0.02, -1.0)
        .unwrap_err();
    assert!(err.to_string().contains("prune horizon"), "{err}");
}
