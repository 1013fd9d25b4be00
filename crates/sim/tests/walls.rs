//! Walls: the generated frozen points fill exactly the band behind each surface at the requested density, never
//! move, and bounce-back keeps every mobile particle in the channel at every step, for every topology.

use plugflow_core::channel::Channel;
use plugflow_sim::{Engine, Scene};

/// A small channel with a strong body force and a large time step, so that particles hit the walls hard and
/// often: 10 × 12 × 6 (two wavelengths of 5 along x), A = 2, walls of t_w = 1.
const CHANNEL: &str = r#"
seed = 11
[box]
lengths = [10.0, 12.0, 6.0]
[run]
dt = 0.02
steps = 600
[[species]]
name = "fluid"
mass = 1.0
number_density = 3.0
[[species]]
name = "wall"
mass = 1.0
number_density = 3.0
[[pairs]]
kind = "dpd"
species = ["fluid", "fluid"]
a = 25.0
gamma = 4.5
[[pairs]]
kind = "dpd"
species = ["fluid", "wall"]
a = 9.01
gamma = 4.5
[walls]
species = "wall"
topology = "sinusoid"
amplitude = 2.0
wavelength = 5.0
structure_steps = 300
[body_force]
kind = "constant"
force = [0.3, 0.0, 0.0]
species = ["fluid"]
"#;

fn scene(topology: &str) -> Scene {
    let mut sets = vec![format!("walls.topology={topology}")];
    if topology == "planar" {
        sets.push("walls.amplitude=0".into());
        // toml_edit cannot delete a key through --set; the planar scene is written without a wavelength.
        let text = CHANNEL.replace("wavelength = 5.0\n", "");
        return Scene::from_toml(&text, "channel.toml".as_ref(), &sets).expect("scene");
    }
    Scene::from_toml(CHANNEL, "channel.toml".as_ref(), &sets).expect("scene")
}

const TOPOLOGIES: [&str; 4] = ["planar", "sinusoid", "sawtooth", "square"];

fn channel(engine: &Engine) -> Channel {
    *engine.channel().expect("the scene has walls")
}

#[test]
fn wall_points_fill_the_band_behind_each_surface_at_the_wall_density() {
    for topology in TOPOLOGIES {
        let s = scene(topology);
        let e = Engine::new(&s).expect("engine");
        let c = channel(&e);
        let p = e.particles();
        let wall = s.walls.as_ref().expect("walls").species as u16;
        let mut n = 0;
        for i in 0..p.len() {
            if p.species[i] != wall {
                continue;
            }
            n += 1;
            let (x, y) = (p.pos[0][i], p.pos[1][i]);
            assert!(
                !c.in_channel(x, y),
                "{topology}: wall point in the channel at ({x}, {y})"
            );
            let d = c.nearest(x, y).distance;
            assert!(
                d <= c.thickness + 1e-12,
                "{topology}: wall point {d} behind the surface"
            );
            assert_eq!([p.vel[0][i], p.vel[1][i], p.vel[2][i]], [0.0; 3]);
        }
        // The points are a piece of an incompressible fluid: their number is the density times the band's
        // volume to within a few per cent (Poisson counting alone would allow ±√N ≈ ±5 % here).
        let expected = s.species[1].count as f64;
        let rel = (n as f64 - expected).abs() / expected;
        eprintln!("{topology}: {n} wall points, {expected} expected");
        assert!(
            rel < 0.05,
            "{topology}: {n} wall points, {expected} expected"
        );
    }
}

#[test]
fn no_mobile_particle_ever_ends_a_step_inside_a_wall() {
    for topology in TOPOLOGIES {
        let s = scene(topology);
        let mut e = Engine::new(&s).expect("engine");
        let c = channel(&e);
        let walls: Vec<[f64; 3]> = wall_points(&e);
        for step in 1..=s.steps {
            e.step();
            let p = e.particles();
            for i in 0..p.len() {
                if p.species[i] == 0 {
                    let (x, y) = (p.pos[0][i], p.pos[1][i]);
                    assert!(
                        c.in_channel(x, y),
                        "{topology}, step {step}: particle {} at ({x}, {y}) is inside a wall",
                        p.id[i]
                    );
                }
            }
        }
        assert_eq!(wall_points(&e), walls, "{topology}: wall points moved");
        let bounced = e.bounce_backs()[0];
        eprintln!("{topology}: {bounced} bounce-backs");
        // The test is only meaningful if particles did cross: with F_D = 0.3 and Δt = 0.02 thousands do.
        assert!(bounced > 1000, "{topology}: only {bounced} bounce-backs");
        assert_eq!(e.bounce_backs()[1], 0);
        assert!(e.find_non_finite().is_none());
    }
}

fn wall_points(e: &Engine) -> Vec<[f64; 3]> {
    let p = e.particles();
    let mut out: Vec<(u32, [f64; 3])> = (0..p.len())
        .filter(|&i| p.species[i] == 1)
        .map(|i| (p.id[i], [p.pos[0][i], p.pos[1][i], p.pos[2][i]]))
        .collect();
    out.sort_by_key(|(id, _)| *id);
    out.into_iter().map(|(_, r)| r).collect()
}

#[test]
fn a_particle_driven_into_a_planar_wall_is_mirrored_and_reversed() {
    use plugflow_core::Particles;
    use plugflow_core::channel::Topology;
    use plugflow_sim::walls::BounceBack;
    let c = Channel {
        topology: Topology::Planar,
        amplitude: 0.0,
        wavelength: 10.0,
        thickness: 1.0,
        ly: 12.0,
    };
    let b = BounceBack::new(c, vec![true], vec![2.0], vec![0.0]);
    let mut p = Particles::default();
    // Drifted by Δt·v = (0.02, −0.05, 0.01) from (3, 1.03, 2) to (3.02, 0.98, 2.01): 0.02 past the surface.
    p.push(0, 0, [3.02, 0.98, 2.01], [2.0, -5.0, 1.0]);
    // Upper wall, crossing at y = 11.
    p.push(1, 0, [5.0, 11.01, 1.0], [0.0, 3.0, 0.0]);
    let mut counts = vec![0];
    let mut impulse = [[0.0; 3]; 2];
    b.apply(&mut p, 0.01, &mut counts, &mut impulse, &[]);
    assert_eq!(counts, [2]);
    // 2·m·v of each: m = 2, v = (2, −5, 1) into the lower wall and (0, 3, 0) into the upper one.
    assert_eq!(impulse, [[8.0, -20.0, 4.0], [0.0, 12.0, 0.0]]);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(p.pos[1][0], 1.02), "y = {}", p.pos[1][0]);
    // The reversed remainder of the path: the crossing is at 3/5 of the step, the last 2/5 run backwards.
    assert!(close(p.pos[0][0], 3.0 + 0.02 * 0.2) && close(p.pos[2][0], 2.0 + 0.01 * 0.2));
    assert_eq!([p.vel[0][0], p.vel[1][0], p.vel[2][0]], [-2.0, 5.0, -1.0]);
    assert!(close(p.pos[1][1], 10.99));
    assert_eq!(p.vel[1][1], -3.0);
}

#[test]
fn walled_runs_are_identical_for_one_and_two_threads() {
    let s = scene("square");
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut e = Engine::new(&s).expect("engine");
            for _ in 0..200 {
                e.step();
            }
            (e.state_sha256(), e.bounce_backs().to_vec())
        })
    };
    assert_eq!(run(1), run(2));
}

/// Colloids (R = 1.25, φ_free ≈ 0.3) with the solvent in a 10 × 14 × 8 channel, everything pushed down into the
/// lower wall and along x, so that colloids hit the surface often.
fn colloid_channel(topology: &str) -> Scene {
    let text = CHANNEL
        .replace("lengths = [10.0, 12.0, 6.0]", "lengths = [10.0, 14.0, 8.0]")
        .replace("dt = 0.02", "dt = 0.01")
        .replace(
            "[[pairs]]\nkind = \"dpd\"\nspecies = [\"fluid\", \"fluid\"]",
            "[[species]]\nname = \"colloid\"\nradius = 1.25\nvolume_fraction = 0.3\n\
             [[pairs]]\nkind = \"dpd\"\nspecies = [\"colloid\", \"fluid\"]\na = 12.5\ngamma = 4.5\n\
             [[pairs]]\nkind = \"dpd\"\nspecies = [\"colloid\", \"wall\"]\na = 12.5\ngamma = 4.5\n\
             [[pairs]]\nkind = \"double-layer\"\nspecies = [\"colloid\", \"colloid\"]\nf0 = 25.0\nkappa = 5.0\n\
             [[pairs]]\nkind = \"lubrication\"\nspecies = [\"colloid\", \"colloid\"]\n\
             [[pairs]]\nkind = \"lubrication\"\nspecies = [\"colloid\", \"wall\"]\n\
             [[pairs]]\nkind = \"dpd\"\nspecies = [\"fluid\", \"fluid\"]",
        )
        .replace("force = [0.3, 0.0, 0.0]\nspecies = [\"fluid\"]", "force = [0.3, -2.0, 0.0]\nspecies = [\"fluid\", \"colloid\"]");
    let mut sets = vec![format!("walls.topology={topology}")];
    let text = if topology == "planar" {
        sets.push("walls.amplitude=0".into());
        text.replace("wavelength = 5.0\n", "")
    } else {
        text
    };
    Scene::from_toml(&text, "colloid-channel.toml".as_ref(), &sets).expect("scene")
}

#[test]
fn no_colloid_centre_ever_comes_closer_to_a_surface_than_its_radius() {
    for topology in TOPOLOGIES {
        let s = colloid_channel(topology);
        let colloid = s
            .species
            .iter()
            .position(|sp| sp.radius > 0.0)
            .expect("colloids") as u16;
        let mut e = Engine::new(&s).expect("engine");
        let c = channel(&e);
        for step in 1..=s.steps {
            e.step();
            let p = e.particles();
            for i in 0..p.len() {
                let (x, y) = (p.pos[0][i], p.pos[1][i]);
                if p.species[i] == 0 {
                    assert!(
                        c.in_channel(x, y),
                        "{topology}, step {step}: fluid in a wall"
                    );
                } else if p.species[i] == colloid {
                    let d = c.nearest(x, y).distance;
                    assert!(
                        c.in_channel(x, y)
                            && d >= 1.25 * (1.0 - plugflow_sim::walls::CONTACT_TOLERANCE),
                        "{topology}, step {step}: colloid {} at ({x}, {y}) is {d} from the surface",
                        p.id[i]
                    );
                }
            }
        }
        let bounced = e.bounce_backs()[colloid as usize];
        eprintln!(
            "{topology}: {bounced} colloid bounce-backs, {} fluid",
            e.bounce_backs()[0]
        );
        // Meaningful only if colloids did reach the surface.
        assert!(
            bounced > 10,
            "{topology}: only {bounced} colloid bounce-backs"
        );
        assert!(e.find_non_finite().is_none());
    }
}

#[test]
fn suspension_runs_are_identical_for_one_and_two_threads() {
    let s = colloid_channel("sawtooth");
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut e = Engine::new(&s).expect("engine");
            for _ in 0..200 {
                e.step();
            }
            (
                e.state_sha256(),
                e.bounce_backs().to_vec(),
                e.thermo().pressure.to_bits(),
            )
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn bounce_backs_past_the_limit_stop_the_run_naming_the_species() {
    // Thermal motion alone bounces ≈ 1.45·Δt = 0.03 times per near-wall particle per step at Δt = 0.02
    // (docs/validation.md); with the limit at 0.01 the first thermo row stops the run.
    let mut s = scene("planar");
    s.max_bounce_rate = 0.01;
    s.output.thermo_interval = 50;
    let mut e = Engine::new(&s).expect("engine");
    let err =
        plugflow_sim::run::run(&mut e, &s, &mut plugflow_sim::run::Quiet).expect_err("must fail");
    let msg = err.to_string();
    assert!(
        msg.contains("unstable at step 50")
            && msg.contains("near-wall fluid particle")
            && msg.contains("run.max_bounce_rate"),
        "{msg}"
    );
}

/// BAOAB's exact wall drift moves the colloids in the gap once more inside the step, after the sweep (with wall
/// substeps, bouncing them inside it), and the lubrication sweeps update the colloid–wall pairs several times:
/// with any of them the colloids must still never end
/// a step inside a wall, the run must be the same bits for 1 and 2 threads and across a restart, and the option
/// must change the trajectory (colloids do reach the gap: the body force drives them down).
#[test]
fn the_wall_options_of_baoab_keep_colloids_out_and_are_reproducible() {
    use plugflow_sim::integrator::{Integrator, SplittingOrder};
    let base = colloid_channel("sinusoid");
    let with = |exact_wall_drift, lubrication_sweeps, wall_substeps| Scene {
        integrator: Integrator::Shardlow {
            colloid_substeps: 1,
            order: SplittingOrder::Baoab,
            exact_wall_drift,
            lubrication_sweeps,
            wall_substeps,
        },
        ..base.clone()
    };
    let colloid = base
        .species
        .iter()
        .position(|sp| sp.radius > 0.0)
        .expect("colloids") as u16;
    let steps = 400;
    let run = |s: &Scene, threads, restart_at: Option<u64>| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut e = Engine::new(s).expect("engine");
            let c = channel(&e);
            while e.step_count() < steps {
                if Some(e.step_count()) == restart_at {
                    e = Engine::restore(s, e.state()).expect("restore");
                }
                e.step();
                let p = e.particles();
                for i in (0..p.len()).filter(|&i| p.species[i] == colloid) {
                    let (x, y) = (p.pos[0][i], p.pos[1][i]);
                    let d = c.nearest(x, y).distance;
                    assert!(
                        c.in_channel(x, y)
                            && d >= 1.25 * (1.0 - plugflow_sim::walls::CONTACT_TOLERANCE),
                        "step {}: colloid {} is {d} from the surface",
                        e.step_count(),
                        p.id[i]
                    );
                }
            }
            e.state_sha256()
        })
    };
    let plain = run(&with(false, 1, 1), 2, None);
    for s in [
        with(true, 1, 1),
        with(false, 4, 1),
        with(true, 4, 1),
        with(true, 2, 6),
    ] {
        let one = run(&s, 1, None);
        assert_eq!(one, run(&s, 2, None), "1 and 2 threads");
        assert_eq!(one, run(&s, 2, Some(steps / 2 + 1)), "restart");
        assert_ne!(one, plain, "the option changes nothing");
    }
}

/// An ideal gas of colloids between two planar walls, with nothing but their lubrication against the surfaces
/// (which alone thermalises their normal velocity) and the bounce-back: a friction with its noise and no
/// conservative force (the one solvent point and its DPD pair only give the scene the neighbour list it must
/// have, and the sparse wall points, which nothing here touches, the walls). In equilibrium the density across the gap is then uniform and the normal velocity Maxwellian whatever
/// ζ(ξ) is, so each colloid meets a wall 2·√(kT/2πm)/W times per unit time, W the width its centre can take.
/// Returns that rate and its standard error over 20 blocks, for BAOAB's exact wall drift at `dt` with
/// `wall_substeps`, over `time` after 20 τ.
fn ideal_gas_bounce_rate(dt: f64, wall_substeps: u32, time: f64) -> (f64, f64) {
    let text = format!(
        r#"
seed = 5
kT = 1.0
[box]
lengths = [18.0, 7.0, 18.0]
[run]
dt = {dt}
steps = 1
[integrator]
kind = "shardlow"
order = "baoab"
exact_wall_drift = true
wall_substeps = {wall_substeps}
[[species]]
name = "colloid"
radius = 1.25
mass = 24.54
count = 80
[[species]]
name = "wall"
mass = 1.0
number_density = 0.3
[[pairs]]
kind = "lubrication"
species = ["colloid", "wall"]
viscosity = 0.957
[[species]]
name = "fluid"
mass = 1.0
count = 1
[[pairs]]
kind = "dpd"
species = ["fluid", "fluid"]
a = 25.0
gamma = 4.5
[walls]
species = "wall"
topology = "planar"
amplitude = 0.0
structure_steps = 50
"#
    );
    let s = Scene::from_toml(&text, "ideal-gas.toml".as_ref(), &[]).expect("scene");
    let colloid = s
        .species
        .iter()
        .position(|sp| sp.radius > 0.0)
        .expect("colloids");
    let mut e = Engine::new(&s).expect("engine");
    for _ in 0..(20.0 / dt) as u64 {
        e.step();
    }
    let blocks = 20;
    let per_block = (time / dt / blocks as f64) as u64;
    let rates: Vec<f64> = (0..blocks)
        .map(|_| {
            let before = e.bounce_backs()[colloid];
            for _ in 0..per_block {
                e.step();
            }
            (e.bounce_backs()[colloid] - before) as f64 / (80.0 * per_block as f64 * dt)
        })
        .collect();
    let m = rates.iter().sum::<f64>() / blocks as f64;
    let var = rates.iter().map(|r| (r - m).powi(2)).sum::<f64>() / (blocks * (blocks - 1)) as f64;
    (m, var.sqrt())
}

/// Quantity: the ideal gas's wall-collision rate per colloid at Δt = 0.03 (γΔt = 3.4 at the ξ_min cap).
/// Reference: 2·√(kT/2πm)/W, exact for the continuous dynamics. Tolerance: 3 standard errors of the run (±4 %,
/// 2 000 τ; the rate is super-Poissonian, fast colloids keep their speed between the gaps). The wall substeps
/// (12 per step: Δt/12 = 0.0025, the suspension study's reference step) must meet it; the single exact flow
/// must not (measured +41 ± 7 %), or the test could not tell the two apart.
#[test]
fn wall_substeps_meet_the_wall_as_often_as_the_continuous_dynamics() {
    let w = 7.0 - 2.0 - 2.5;
    let exact = 2.0 * (1.0 / (2.0 * std::f64::consts::PI * 24.54)).sqrt() / w;
    let check = |ws: u32| {
        let (rate, err) = ideal_gas_bounce_rate(0.03, ws, 2000.0);
        eprintln!(
            "substeps {ws}: {rate:.4} ± {err:.4} per colloid and τ ({:+.1} ± {:.1} % of {exact:.4})",
            100.0 * (rate / exact - 1.0),
            100.0 * err / exact
        );
        (rate - exact) / err
    };
    let walked = check(12);
    assert!(
        walked.abs() < 3.0,
        "wall substeps: {walked:.1} σ from the exact rate"
    );
    let single = check(1);
    assert!(
        single > 3.0,
        "one exact flow per step: only {single:.1} σ above the exact rate"
    );
}
