//! Exact properties of the engine: momentum conservation, the body force's impulse, and bit-identical
//! trajectories for any number of threads.

use plugflow_sim::{Engine, Scene};

const FLUID: &str = r#"
seed = 7
[box]
lengths = [8.0, 9.0, 10.0]
[run]
dt = 0.01
steps = 300
[[species]]
name = "fluid"
mass = 1.0
number_density = 3.0
[[pairs]]
kind = "dpd"
species = ["fluid", "fluid"]
a = 25.0
gamma = 4.5
"#;

fn scene(overrides: &[&str]) -> Scene {
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::from_toml(FLUID, "inline.toml".as_ref(), &sets).expect("scene")
}

fn run(scene: &Scene, threads: usize) -> Engine {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut e = Engine::new(scene).expect("engine");
        for _ in 0..scene.steps {
            e.step();
        }
        e
    })
}

#[test]
fn total_momentum_is_conserved_to_round_off() {
    // Each pair force is added to i and subtracted from j with the same bits, so Σ F vanishes up to the rounding
    // of the per-particle sums: about sqrt(N)·ε·|F| ≈ 1e-13 per step for N = 2160, |F| ~ 30. Over 300 steps the
    // drift stays below 1e-10; a pair force applied to one side only would give O(1).
    let s = scene(&[]);
    let e0 = Engine::new(&s).expect("engine");
    let p0 = e0.thermo().momentum;
    let e = run(&s, 2);
    let p = e.thermo().momentum;
    for a in 0..3 {
        assert!(
            (p[a] - p0[a]).abs() < 1e-10,
            "axis {a}: momentum {} → {}",
            p0[a],
            p[a]
        );
    }
    assert!(
        e.neighbor_list().builds() > 5,
        "the test must cross several list rebuilds"
    );
}

#[test]
fn a_constant_body_force_adds_exactly_its_impulse() {
    // dP/dt = N·F exactly (the pair forces cancel), so after t = steps·Δt, P_x = N·F·t up to round-off.
    let s = scene(&[
        "body_force.kind=constant",
        "body_force.force=[0.05, 0, 0]",
        "body_force.species=[\"fluid\"]",
    ]);
    let e = run(&s, 2);
    let n = e.particles().len() as f64;
    let expected = n * 0.05 * s.steps as f64 * s.dt;
    let p = e.thermo().momentum;
    assert!(
        (p[0] - expected).abs() < 1e-9 * expected,
        "P_x = {} vs N·F·t = {expected}",
        p[0]
    );
    assert!(p[1].abs() < 1e-10 && p[2].abs() < 1e-10);
}

#[test]
fn one_two_and_three_threads_give_the_bit_identical_trajectory() {
    let s = scene(&["run.steps=200"]);
    let one = run(&s, 1);
    let two = run(&s, 2);
    assert_eq!(one.state_sha256(), two.state_sha256());
    assert_eq!(one.thermo(), two.thermo());
    // An odd count splits the chunks differently again (and oversubscribes a 2-core machine, which is fine).
    assert_eq!(one.state_sha256(), run(&s, 3).state_sha256());
    // And the hash is sensitive: another seed gives another state.
    let other = run(&scene(&["run.steps=200", "seed=8"]), 2);
    assert_ne!(one.state_sha256(), other.state_sha256());
}

#[test]
fn a_blown_up_time_step_is_reported_with_its_step() {
    // Δt = 0.5 is an order of magnitude past the DPD stability limit: the temperature runs away within steps.
    let s = scene(&[
        "run.dt=0.5",
        "run.steps=200",
        "output.thermo_interval=1",
        "output.sample_interval=1",
    ]);
    let mut e = Engine::new(&s).expect("engine");
    let err =
        plugflow_sim::run::run(&mut e, &s, &mut plugflow_sim::run::Quiet).expect_err("must fail");
    let msg = err.to_string();
    assert!(
        msg.contains("unstable at step") && msg.contains("reduce run.dt"),
        "{msg}"
    );
}

#[test]
fn a_checkpointed_and_restored_engine_continues_bit_for_bit() {
    // λ = 0.65 as well, so that the velocity prediction (which a checkpoint does not store) is exercised.
    for lambda in ["0.5", "0.65"] {
        let s = scene(&[
            "integrator.kind=groot-warren",
            &format!("integrator.lambda={lambda}"),
        ]);
        let straight = run(&s, 2);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool");
        let resumed = pool.install(|| {
            let mut e = Engine::new(&s).expect("engine");
            for _ in 0..137 {
                e.step();
            }
            let path = std::env::temp_dir().join(format!(
                "plugflow-engine-{}-{lambda}.ckpt",
                std::process::id()
            ));
            plugflow_sim::checkpoint::write(&path, &e.state(), "hash", serde_json::json!({"k": 1}))
                .expect("write");
            let (header, state) = plugflow_sim::checkpoint::read(&path).expect("read");
            let _ = std::fs::remove_file(&path);
            assert_eq!(header.step, 137);
            assert_eq!(header.extra["k"], 1);
            assert_eq!(state, e.state(), "the checkpoint does not round-trip");
            let mut r = Engine::restore(&s, state).expect("restore");
            while r.step_count() < s.steps {
                r.step();
            }
            r
        });
        assert_eq!(
            straight.state_sha256(),
            resumed.state_sha256(),
            "λ = {lambda}"
        );
    }
}

#[test]
fn per_particle_stress_sums_to_minus_the_virial() {
    // Σ_i trace S_i = −½ Σ_i Σ_j r_ij·F_ij = −Σ_pairs r_ij·F_ij: the pressure's virial, per class and in total.
    let s = scene(&[]);
    let e = run(&s, 2);
    let stress = e.particle_stress();
    assert_eq!(stress.len(), 1, "one declared pair, one class");
    assert_eq!(e.stress_classes(), ["fluid_fluid"]);
    let trace: f64 = stress[0].iter().map(|t| t[0] + t[1] + t[2]).sum();
    let thermo = e.thermo();
    let volume = 8.0 * 9.0 * 10.0;
    let n = e.particles().len() as f64;
    let kinetic: f64 = 3.0 * (n - 1.0) * thermo.kt;
    let virial = 3.0 * volume * thermo.pressure - kinetic;
    assert!(
        (trace + virial).abs() < 1e-9 * virial.abs(),
        "Σ trace S = {trace}, −virial = {}",
        -virial
    );
    // The off-diagonal components are symmetric by construction; their sum is small against the trace.
    let xy: f64 = stress[0].iter().map(|t| t[3]).sum();
    assert!(xy.abs() < 0.05 * trace.abs());
}

/// A periodic suspension: 37 colloids of R = 1.25 (φ = 0.30) in the DPD solvent, with every colloid interaction
/// of MODEL.md (colloid–fluid DPD from the surface, double layer, lubrication with its fluctuations).
const SUSPENSION: &str = r#"
seed = 5
[box]
lengths = [10.0, 10.0, 10.0]
[run]
dt = 0.005
steps = 300
[[species]]
name = "fluid"
mass = 1.0
number_density = 3.0
[[species]]
name = "colloid"
radius = 1.25
volume_fraction = 0.30
[[pairs]]
kind = "dpd"
species = ["fluid", "fluid"]
a = 25.0
gamma = 4.5
[[pairs]]
kind = "dpd"
species = ["colloid", "fluid"]
a = 12.5
gamma = 4.5
[[pairs]]
kind = "double-layer"
species = ["colloid", "colloid"]
f0 = 25.0
kappa = 5.0
[[pairs]]
kind = "lubrication"
species = ["colloid", "colloid"]
"#;

fn suspension(overrides: &[&str]) -> Scene {
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::from_toml(SUSPENSION, "suspension.toml".as_ref(), &sets).expect("scene")
}

#[test]
fn a_suspension_conserves_momentum_and_restarts_bit_for_bit() {
    // Colloid–fluid DPD, double layer and lubrication (with its random force) all act pairwise, so the total
    // momentum stays at its initial zero to round-off (as for the fluid: < 1e-10 over 300 steps); a force
    // applied to one side only would give O(1).
    let s = suspension(&[]);
    assert_eq!(s.species[1].count, 37);
    let straight = run(&s, 2);
    let p = straight.thermo().momentum;
    assert!(p.iter().all(|v| v.abs() < 1e-10), "momentum {p:?}");
    let resumed = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| {
            let mut e = Engine::new(&s).expect("engine");
            for _ in 0..151 {
                e.step();
            }
            let mut r = Engine::restore(&s, e.state()).expect("restore");
            while r.step_count() < s.steps {
                r.step();
            }
            r
        });
    assert_eq!(
        straight.state_sha256(),
        resumed.state_sha256(),
        "restart on 1 thread vs straight on 2"
    );
}

/// The pruned list (`neighbor.prune`, on by default) changes no bit: the fluid and the suspension, pruned with
/// the default allowances, with a prune due almost every step (a thin skin and no horizon) and not at all, end
/// in the same state; and the pruned runs did prune between builds.
#[test]
fn pruning_the_neighbour_list_changes_no_bit() {
    type Make = fn(&[&str]) -> Scene;
    for (name, sets) in [("fluid", scene as Make), ("suspension", suspension)] {
        let unpruned = run(&sets(&["neighbor.prune=false"]), 2);
        assert_eq!(unpruned.neighbor_list().prunes(), 0);
        for extra in [
            &[][..],
            &["neighbor.prune_skin=0.001", "neighbor.prune_horizon=0"][..],
        ] {
            let pruned = run(&sets(extra), 2);
            let list = pruned.neighbor_list();
            assert!(
                list.prunes() > list.builds(),
                "{name} {extra:?}: {} prunes in {} builds",
                list.prunes(),
                list.builds()
            );
            assert!(list.pairs() < list.outer().pairs());
            assert_eq!(
                pruned.state_sha256(),
                unpruned.state_sha256(),
                "{name} {extra:?}: pruned and unpruned differ"
            );
        }
    }
}

#[test]
fn suspension_stress_classes_sum_to_minus_the_virial() {
    let s = suspension(&[]);
    let e = run(&s, 2);
    assert_eq!(
        e.stress_classes(),
        ["fluid_fluid", "fluid_colloid", "colloid_colloid"]
    );
    let stress = e.particle_stress();
    let trace: f64 = stress.iter().flatten().map(|t| t[0] + t[1] + t[2]).sum();
    let thermo = e.thermo();
    let n = e.particles().len() as f64;
    let virial = 3.0 * 1000.0 * thermo.pressure - 3.0 * (n - 1.0) * thermo.kt;
    assert!(
        (trace + virial).abs() < 1e-9 * virial.abs(),
        "Σ trace S = {trace}, −virial = {}",
        -virial
    );
    // Every class carries stress: the colloid classes are not silently empty.
    for (k, class) in stress.iter().enumerate() {
        let t: f64 = class.iter().map(|t| t[0] + t[1] + t[2]).sum();
        assert!(
            t.abs() > 1.0,
            "class {} has trace {t}",
            e.stress_classes()[k]
        );
    }
}

#[test]
fn a_suspension_past_its_time_step_limit_stops_with_the_step_and_the_cause() {
    // At Δt = 0.05 the lubrication friction of a close pair (ζ ≤ 705 m/τ on a reduced mass of 12.3) is far past
    // the explicit integrator's limit ζ·Δt/m < 2: the colloids blow up within a few steps.
    let s = suspension(&[
        "run.dt=0.05",
        "run.steps=2000",
        "output.thermo_interval=1",
        "output.sample_interval=1",
    ]);
    let mut e = Engine::new(&s).expect("engine");
    let err =
        plugflow_sim::run::run(&mut e, &s, &mut plugflow_sim::run::Quiet).expect_err("must fail");
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(
        msg.contains("unstable at step") && msg.contains("reduce run.dt"),
        "{msg}"
    );
    assert!(
        msg.contains("colloid") || msg.contains("non-finite") || msg.contains("ran away"),
        "the cause is named: {msg}"
    );
}

#[test]
fn a_force_per_unit_mass_gives_each_species_its_mass_times_the_impulse() {
    // `per = "mass"` drives the colloids with m_C·F (a pressure gradient's force on a density-matched volume):
    // the pair forces cancel, so P_x after t is F·t·Σ_s N_s·m_s exactly; `per = "particle"` on the same species
    // gives F·t·(N_fluid + N_colloid), and the fluid alone (the default, the paper's) F·t·N_fluid.
    let t = |s: &Scene| s.steps as f64 * s.dt;
    for (per, colloid_weight) in [("mass", None), ("particle", Some(1.0))] {
        let s = suspension(&[
            "run.steps=50",
            "body_force.kind=constant",
            "body_force.force=[0.05, 0, 0]",
            "body_force.species=[\"fluid\", \"colloid\"]",
            &format!("body_force.per=\"{per}\""),
        ]);
        let (nf, nc) = (s.species[0].count as f64, s.species[1].count as f64);
        let mc = s.species[1].mass;
        let e = run(&s, 2);
        let expected = 0.05 * t(&s) * (nf * s.species[0].mass + nc * colloid_weight.unwrap_or(mc));
        let p = e.thermo().momentum[0];
        assert!(
            (p - expected).abs() < 1e-9 * expected,
            "per {per}: P_x = {p} vs {expected}"
        );
    }
    let bad = Scene::from_toml(
        SUSPENSION,
        "suspension.toml".as_ref(),
        &[
            "body_force.kind=constant".into(),
            "body_force.force=[0.05, 0, 0]".into(),
            "body_force.species=[\"fluid\"]".into(),
            "body_force.per=\"volume\"".into(),
        ],
    )
    .unwrap_err();
    assert!(bad.to_string().contains("per"), "{bad}");
}

/// The splitting integrator's friction sweep is serial in a fixed pair order, and its noise is the counter-based
/// one, so its trajectories must be as reproducible as velocity Verlet's: the same bits for 1 and 2 threads and
/// after a checkpoint and restore mid-run, for the fluid and for the suspension (DPD, colloid–fluid DPD,
/// lubrication with its noise, and the double layer).
#[test]
fn the_splitting_integrator_is_bit_identical_for_any_thread_count_and_across_a_restart() {
    for s in [
        scene(&["integrator.kind=shardlow", "run.steps=200"]),
        suspension(&["integrator.kind=shardlow"]),
        suspension(&["integrator.kind=shardlow", "integrator.colloid_substeps=4"]),
        suspension(&["integrator.kind=shardlow", "integrator.order=baoab"]),
        suspension(&[
            "integrator.kind=shardlow",
            "integrator.order=baoab",
            "integrator.lubrication_sweeps=4",
        ]),
    ] {
        let one = run(&s, 1);
        let two = run(&s, 2);
        assert_eq!(
            one.state_sha256(),
            two.state_sha256(),
            "{}",
            s.path.display()
        );
        assert!(
            one.neighbor_list().builds() > 3,
            "the test must cross list rebuilds"
        );
        let resumed = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool")
            .install(|| {
                let mut e = Engine::new(&s).expect("engine");
                for _ in 0..(s.steps / 2 + 1) {
                    e.step();
                }
                let mut r = Engine::restore(&s, e.state()).expect("restore");
                while r.step_count() < s.steps {
                    r.step();
                }
                r
            });
        assert_eq!(
            one.state_sha256(),
            resumed.state_sha256(),
            "restart: {}",
            s.path.display()
        );
        // Another integrator gives another trajectory: the sweep is not silently skipped.
        let other = run(
            &Scene {
                integrator: plugflow_sim::integrator::Integrator::GrootWarren { lambda: 0.5 },
                ..s.clone()
            },
            2,
        );
        assert_ne!(one.state_sha256(), other.state_sha256());
    }
}

/// Each pair's friction update gives i and j opposite impulses, so the splitting keeps the suspension's total
/// momentum at zero to round-off (the bound of the explicit test above), and its per-particle stress, which holds
/// the sweep's impulses / Δt beside the conservative forces, still sums to minus the virial of the pressure.
#[test]
fn the_splitting_integrator_conserves_momentum_and_its_stress_sums_to_the_virial() {
    // Four lubrication sweeps add their impulses over the step: the stress must still hold all of them.
    for (order, sweeps) in [("s1", 1), ("baoab", 1), ("baoab", 4)] {
        splitting_stress_sums_to_the_virial(order, sweeps);
    }
}

fn splitting_stress_sums_to_the_virial(order: &str, sweeps: u32) {
    let s = suspension(&[
        "integrator.kind=shardlow",
        &format!("integrator.order={order}"),
        &format!("integrator.lubrication_sweeps={sweeps}"),
    ]);
    let e = run(&s, 2);
    let thermo = e.thermo();
    assert!(
        thermo.momentum.iter().all(|v| v.abs() < 1e-10),
        "momentum {:?}",
        thermo.momentum
    );
    let stress = e.particle_stress();
    let trace: f64 = stress.iter().flatten().map(|t| t[0] + t[1] + t[2]).sum();
    let n = e.particles().len() as f64;
    let virial = 3.0 * 1000.0 * thermo.pressure - 3.0 * (n - 1.0) * thermo.kt;
    assert!(
        (trace + virial).abs() < 1e-9 * virial.abs(),
        "Σ trace S = {trace}, −virial = {}",
        -virial
    );
    // The colloid–colloid class holds the lubrication impulses of the sweep as well as the double layer.
    let colloid_colloid: f64 = stress[2].iter().map(|t| t[0] + t[1] + t[2]).sum();
    assert!(colloid_colloid.abs() > 1.0);
}

/// Under BAOAB the sweep's stress is taken inside the step, and only for steps it is asked for
/// (`request_stress`): a step asked for gives the stress of an engine that always caches it, bit for bit, the
/// trajectory does not depend on the asking, and a step not asked for refuses to give a stress without its friction.
#[test]
fn baoab_stress_is_kept_for_the_steps_that_ask_for_it() {
    let s = suspension(&["integrator.kind=shardlow", "integrator.order=baoab"]);
    let mut always = Engine::new(&s).expect("engine");
    let mut asked = Engine::new(&s).expect("engine");
    for step in 1..=s.steps {
        asked.request_stress(step == s.steps);
        always.step();
        asked.step();
    }
    assert_eq!(always.state_sha256(), asked.state_sha256());
    assert_eq!(always.particle_stress(), asked.particle_stress());
    asked.request_stress(false);
    asked.step();
    let refused =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| asked.particle_stress()));
    assert!(refused.is_err(), "a step without the request gave a stress");
}

/// Where velocity Verlet blows up (Δt = 0.05, the lubrication friction ζΔt/μ far past 2: the test above), the
/// exact friction update stays stable: 2 000 steps (100 τ) complete, and both species keep the thermostat's
/// temperature within 10 % (the time-step error of the conservative forces at this Δt, docs/validation.md,
/// "Large time steps"; the statistical error of these means is below 1 % for the fluid and 3 % for 37 colloids).
#[test]
fn the_splitting_integrator_is_stable_where_velocity_verlet_blows_up() {
    let s = suspension(&[
        "integrator.kind=shardlow",
        "run.dt=0.05",
        "run.steps=2000",
        "output.thermo_interval=10",
        "output.sample_interval=10",
    ]);
    let mut e = Engine::new(&s).expect("engine");
    let mut kt = vec![Vec::new(); 2];
    let summary = plugflow_sim::run::run_with(
        &mut e,
        &s,
        &mut plugflow_sim::run::Quiet,
        &mut |e: &Engine| {
            if e.step_count() > 400 && e.step_count().is_multiple_of(10) {
                let t = e.thermo();
                for (k, v) in kt.iter_mut().enumerate() {
                    v.push(t.species_kt[k]);
                }
            }
        },
    )
    .expect("stable at Δt = 0.05");
    assert_eq!(summary.steps, 2000);
    for (name, v) in ["fluid", "colloid"].iter().zip(&kt) {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        eprintln!("Δt = 0.05, splitting: {name} kT = {mean:.4}");
        assert!((mean - 1.0).abs() < 0.10, "{name} kT = {mean}");
    }
}

/// Two colloids meeting head on under the double layer alone (no solvent, no friction: the splitting's sweep
/// has nothing to do, so a step is velocity Verlet), from h = 3.5 at a closing speed of 4, which drives them
/// to h ≈ −0.6, where k = κF0·e^(−κh) ≈ 2 500. The colloid substeps integrate the double layer with Δt/n, so
/// the largest energy error of the collision, O(Δt²) for velocity Verlet, must fall by n² = 64 with n = 8
/// (tolerance: a factor 2 either way, for the higher orders at ωΔt ≈ 0.3); an error in a half kick would
/// leave an O(Δt) error or none of the gain.
#[test]
fn colloid_substeps_integrate_the_double_layer_with_the_substep() {
    const PAIR: &str = r#"
seed = 1
[box]
lengths = [12.0, 12.0, 12.0]
[run]
dt = 0.02
steps = 100
[integrator]
kind = "shardlow"
[[species]]
name = "colloid"
radius = 1.25
mass = 24.54
count = 2
# One solvent particle at rest with nothing to interact with: the scene must declare a point pair.
[[species]]
name = "fluid"
mass = 1.0
count = 1
[[pairs]]
kind = "dpd"
species = ["fluid", "fluid"]
a = 0.0
gamma = 0.0
[[pairs]]
kind = "double-layer"
species = ["colloid", "colloid"]
f0 = 25.0
kappa = 5.0
"#;
    let layer = plugflow_forces::pair::DoubleLayer::new(25.0, 5.0, 1.0);
    let worst = |substeps: usize| {
        let sets = vec![format!("integrator.colloid_substeps={substeps}")];
        let s = Scene::from_toml(PAIR, "pair.toml".as_ref(), &sets).expect("scene");
        let mut p = plugflow_core::Particles::with_capacity(3);
        p.push(0, 0, [3.0, 6.0, 6.0], [2.0, 0.0, 0.0]);
        p.push(1, 0, [9.0, 6.0, 6.0], [-2.0, 0.0, 0.0]);
        p.push(2, 1, [6.0, 0.5, 0.5], [0.0, 0.0, 0.0]);
        let mut e = Engine::with_particles(&s, p, 0).expect("engine");
        let energy = |e: &Engine| {
            let p = e.particles();
            // The list sorts the particles: find the colloids by id.
            let at = |id: u32| p.id.iter().position(|&i| i == id).expect("colloid");
            let (i, j) = (at(0), at(1));
            let d: Vec<f64> = (0..3)
                .map(|a| e.simbox().minimum_image(p.pos[a][i] - p.pos[a][j], a))
                .collect();
            let h = d.iter().map(|x| x * x).sum::<f64>().sqrt() - 2.5;
            let kinetic: f64 = [i, j]
                .iter()
                .map(|&k| {
                    (0..3)
                        .map(|a| 0.5 * 24.54 * p.vel[a][k].powi(2))
                        .sum::<f64>()
                })
                .sum();
            (kinetic + layer.energy(h), h)
        };
        let (e0, _) = energy(&e);
        let (mut err, mut closest) = (0.0f64, f64::INFINITY);
        while e.step_count() < s.steps {
            e.step();
            let (en, h) = energy(&e);
            err = err.max((en - e0).abs());
            closest = closest.min(h);
        }
        assert!(closest < -0.4, "the colloids met only to h = {closest}");
        err / e0
    };
    let (one, eight) = (worst(1), worst(8));
    eprintln!("largest relative energy error: {one:.3e} (1 substep), {eight:.3e} (8)");
    let gain = one / eight;
    assert!((32.0..128.0).contains(&gain), "gain {gain}, expected ≈ 64");
}
