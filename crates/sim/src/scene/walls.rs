//! `[walls]`: the channel's geometry against the box, and the wall species against the interactions (thick
//! enough for their range, the channel wide enough for a colloid).

use plugflow_core::SimBox;
use plugflow_core::channel::{Channel, Topology};
use plugflow_forces::PairTable;
use plugflow_forces::pair::Lubrication;

use super::{Check, MIN_WAVELENGTH, SceneFile, Species, Walls, WallsSection};
use crate::SimError;

/// The walls of the scene, checked against its species and pair table.
pub(super) fn walls(
    file: &SceneFile,
    channel: Option<Channel>,
    species: &[Species],
    pairs: &PairTable,
    wall_lubrication: Vec<Option<Lubrication>>,
    c: &Check,
) -> Result<Option<Walls>, SimError> {
    Ok(match (&file.walls, channel) {
        (Some(w), Some(channel)) => {
            let k = c.index(species, "walls.species", &w.species)?;
            if species[k].radius != 0.0 {
                return Err(c.bad(
                    "walls.species",
                    format!(
                        "wall points are point particles; \"{}\" has a radius",
                        w.species
                    ),
                ));
            }
            // A point of species s at its closest (its radius from the surface) reaches `cutoff` behind it.
            let reach = (0..species.len())
                .filter_map(|s| pairs.entry(k, s))
                .map(|e| e.dpd.cutoff)
                .fold(0.0, f64::max);
            if channel.thickness < reach {
                return Err(c.bad(
                    "walls.thickness",
                    format!(
                        "{} is thinner than the range of the wall interactions ({reach} r_c): particles \
                         near the surface would feel the empty space behind the wall",
                        channel.thickness
                    ),
                ));
            }
            if let Some(k) = species.iter().position(|s| s.radius > 0.0 && !s.frozen)
                && channel.narrowest_gap() <= 2.0 * species[k].radius
            {
                return Err(c.bad(
                    "walls",
                    format!(
                        "the channel's narrowest opening ({}) leaves no room for a {} of radius {}",
                        channel.narrowest_gap(),
                        species[k].name,
                        species[k].radius
                    ),
                ));
            }
            Some(Walls {
                channel,
                species: k,
                density: species[k].number_density.unwrap_or_default(),
                structure_steps: w.structure_steps,
                reach,
                lubrication: wall_lubrication,
            })
        }
        _ => None,
    })
}

/// Checks the geometry of a `[walls]` section against the box.
pub(super) fn channel(w: &WallsSection, simbox: &SimBox, c: &Check) -> Result<Channel, SimError> {
    let [lx, ly, _] = simbox.lengths();
    let t = w.thickness;
    if !(t.is_finite() && t > 0.0) {
        return Err(c.bad(
            "walls.thickness",
            format!("must be positive and finite, got {t}"),
        ));
    }
    let topology = Topology::from(w.topology);
    let (amplitude, wavelength) = if topology == Topology::Planar {
        if w.amplitude != 0.0 {
            return Err(c.bad(
                "walls.amplitude",
                format!(
                    "planar walls have no ridges, got amplitude {}; choose a rough topology or remove it",
                    w.amplitude
                ),
            ));
        }
        if w.wavelength.is_some() {
            return Err(c.bad(
                "walls.wavelength",
                "planar walls have no wavelength; remove it".into(),
            ));
        }
        (0.0, lx)
    } else {
        let a = w.amplitude;
        if !(a.is_finite() && a > 0.0) {
            return Err(c.bad(
                "walls.amplitude",
                format!(
                    "{} walls need a positive ridge height, got {a}",
                    topology.name()
                ),
            ));
        }
        let Some(l) = w.wavelength else {
            return Err(c.bad(
                "walls.wavelength",
                format!("{} walls need a wavelength", topology.name()),
            ));
        };
        if !(l.is_finite() && l > 0.0) {
            return Err(c.bad(
                "walls.wavelength",
                format!("must be positive and finite, got {l}"),
            ));
        }
        // The frozen points of the wall are about ρ^(-1/3) ≈ 0.7 r_c apart: a shorter wavelength is a surface
        // they cannot draw (and millions of periods would take the set-up minutes to find out).
        if l < MIN_WAVELENGTH {
            return Err(c.bad(
                "walls.wavelength",
                format!(
                    "{l} is shorter than {MIN_WAVELENGTH} r_c, finer than the wall points' spacing can resolve"
                ),
            ));
        }
        let periods = lx / l;
        if (periods - periods.round()).abs() > 1e-9 * periods.max(1.0) || periods.round() < 1.0 {
            return Err(c.bad(
                "walls.wavelength",
                format!(
                    "L_x = {lx} is {periods:.4} wavelengths of {l}: the surface does not tile the periodic box; \
                     make L_x a whole number of wavelengths (e.g. {})",
                    periods.round().max(1.0) * l
                ),
            ));
        }
        (a, l)
    };
    if let Some(h) = w.height {
        let actual = ly - 2.0 * t;
        if (h - actual).abs() > 1e-9 * actual.abs().max(1.0) {
            return Err(c.bad(
                "walls.height",
                format!(
                    "the box gives a channel of L_y − 2·t_w = {actual} between the troughs, not {h}; set \
                     box.lengths[1] = {}",
                    h + 2.0 * t
                ),
            ));
        }
    }
    let channel = Channel {
        topology,
        amplitude,
        wavelength,
        thickness: t,
        ly,
    };
    let gap = channel.narrowest_gap();
    if gap < 1.0 {
        return Err(c.bad(
            "walls.amplitude",
            format!(
                "the ridges reach y = {} and y = {}, leaving a gap of {gap:.3} r_c: the channel is closed \
                 (at least one cutoff is needed); lower the amplitude or the thickness, or raise L_y",
                channel.ridge_top(),
                ly - channel.ridge_top()
            ),
        ));
    }
    if w.structure_steps == 0 {
        return Err(c.bad(
            "walls.structure_steps",
            "must be at least 1: the wall points are cut from an equilibrated fluid".into(),
        ));
    }
    Ok(channel)
}
