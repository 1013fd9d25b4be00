//! `[[species]]`: the particles of each species, counted. Finite-size species first, since their volume is
//! taken from the free volume the point species fill; a density-matched colloid takes the solvent's density.

use plugflow_core::SimBox;
use plugflow_core::channel::Channel;

use super::{Check, SceneFile, Species, VolumeBasis, sphere_volume, wall_volume};
use crate::SimError;

/// The species resolved, and the solvent (the mobile point species filling the free volume at a number
/// density), whose density and friction paper Eq. 8 takes.
pub(super) fn resolve(
    file: &SceneFile,
    simbox: &SimBox,
    channel: Option<&Channel>,
    free: f64,
    c: &Check,
) -> Result<(Vec<Species>, Option<usize>), SimError> {
    let wall_name = file.walls.as_ref().map(|w| w.species.as_str());
    if file.species.is_empty() {
        return Err(c.bad("species", "at least one species is needed".into()));
    }
    let solvent = file.species.iter().position(|s| {
        s.radius == 0.0 && s.number_density.is_some() && wall_name != Some(s.name.as_str())
    });
    // Finite-size species first: their volume is taken from the free volume the point species fill.
    let mut colloid_volume = 0.0;
    let mut counts = vec![0u64; file.species.len()];
    let mut masses = vec![0.0; file.species.len()];
    for (k, s) in file.species.iter().enumerate() {
        let key = |field: &str| format!("species[{k}].{field} ({})", s.name);
        if s.name.is_empty() {
            return Err(c.bad(&format!("species[{k}].name"), "must not be empty".into()));
        }
        if file.species[..k].iter().any(|o| o.name == s.name) {
            return Err(c.bad(&key("name"), "declared twice".into()));
        }
        if !(s.radius.is_finite() && s.radius >= 0.0) {
            return Err(c.bad(
                &key("radius"),
                format!("must be non-negative and finite, got {}", s.radius),
            ));
        }
        masses[k] = match (s.mass, s.radius > 0.0, solvent) {
            (Some(m), ..) => c.positive(&key("mass"), m)?,
            (None, true, Some(f)) => {
                let n = file.species[f].number_density.unwrap_or_default();
                n * sphere_volume(s.radius)
            }
            (None, true, None) => {
                return Err(c.bad(
                    &key("mass"),
                    "give a mass: a colloid is density-matched with the solvent by default, and this scene \
                     has no point species with a number_density to match"
                        .into(),
                ));
            }
            (None, false, _) => {
                return Err(c.bad(&key("mass"), "missing: point particles need a mass".into()));
            }
        };
        if s.radius == 0.0 {
            if s.volume_fraction.is_some() {
                return Err(c.bad(
                    &key("volume_fraction"),
                    "a volume fraction needs a finite-size species (radius > 0); give a number_density or a \
                     count"
                        .into(),
                ));
            }
            continue;
        }
        if wall_name == Some(s.name.as_str()) {
            continue; // rejected below, with the wall checks
        }
        let volume = sphere_volume(s.radius);
        let count = match (s.volume_fraction, s.count, s.number_density) {
            (Some(phi), None, None) => {
                if !(phi.is_finite() && phi > 0.0 && phi < 1.0) {
                    return Err(c.bad(
                        &key("volume_fraction"),
                        format!("must lie strictly between 0 and 1, got {phi}"),
                    ));
                }
                let basis = match s.basis {
                    VolumeBasis::Free => free,
                    VolumeBasis::Box => simbox.volume(),
                };
                (phi * basis / volume).round() as u64
            }
            (None, Some(c), None) => c,
            _ => {
                return Err(c.bad(
                    &key("volume_fraction"),
                    "a finite-size species needs exactly one of volume_fraction and count".into(),
                ));
            }
        };
        if count == 0 {
            return Err(c.bad(
                &key("count"),
                "no particle of this species would be placed".into(),
            ));
        }
        colloid_volume += count as f64 * volume;
        counts[k] = count;
    }
    if file.species.iter().filter(|s| s.radius > 0.0).count() > 1 {
        return Err(c.bad(
            "species",
            "more than one finite-size species: the packing generator places colloids of one radius".into(),
        ));
    }
    let phi_free = colloid_volume / free;
    if phi_free > crate::packing::PHI_LIMIT {
        return Err(c.bad(
            "species",
            format!(
                "the colloids fill φ = {phi_free:.3} of the free volume ({free:.1} r_c³), above what random \
                 packings of equal spheres reach (≈ 0.64, less against walls; the packing generator stops at \
                 {}): use fewer colloids",
                crate::packing::PHI_LIMIT
            ),
        ));
    }
    let mut species = Vec::with_capacity(file.species.len());
    for (k, s) in file.species.iter().enumerate() {
        let key = |field: &str| format!("species[{k}].{field} ({})", s.name);
        let frozen = wall_name == Some(s.name.as_str());
        let count = if s.radius > 0.0 {
            counts[k]
        } else {
            match (s.number_density, s.count) {
                (Some(n), None) => {
                    c.positive(&key("number_density"), n)?;
                    match (channel, frozen) {
                        (Some(ch), true) => (n * wall_volume(ch, simbox.lengths())).round() as u64,
                        _ => (n * (free - colloid_volume)).round() as u64,
                    }
                }
                (None, Some(_)) if frozen => {
                    return Err(c.bad(
                        &key("count"),
                        "the wall species is placed by the wall generator: give its number_density (3 in \
                         MODEL.md), not a count"
                            .into(),
                    ));
                }
                (None, Some(c)) => c,
                _ => {
                    return Err(c.bad(
                        &key("number_density"),
                        "give exactly one of number_density and count".into(),
                    ));
                }
            }
        };
        if count > u32::MAX as u64 / 2 {
            return Err(c.bad(
                &key("count"),
                format!("{count} particles is more than this engine can index"),
            ));
        }
        species.push(Species {
            name: s.name.clone(),
            mass: masses[k],
            radius: s.radius,
            count,
            frozen,
            number_density: s.number_density,
        });
    }
    if species
        .iter()
        .filter(|s| !s.frozen)
        .map(|s| s.count)
        .sum::<u64>()
        < 2
    {
        return Err(c.bad(
            "species",
            "the scene has fewer than two mobile particles".into(),
        ));
    }
    Ok((species, solvent))
}
