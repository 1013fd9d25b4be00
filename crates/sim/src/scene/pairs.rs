//! `[[pairs]]`: the pair interactions between species. Each kind checks its own parameters here, beside the
//! table it fills: DPD (point pairs and the surface-based colloid–solvent coupling) into the [`PairTable`], the
//! double layer and lubrication between colloids into the [`ContactTable`], and lubrication against the wall
//! surface into the wall's per-species table.

use plugflow_forces::PairTable;
use plugflow_forces::contact::ContactTable;
use plugflow_forces::pair::{DoubleLayer, Dpd, Lubrication, solvent_viscosity};

use super::{Check, PairSection, SceneFile, Species};
use crate::SimError;

/// The interactions a scene declares, in their tables.
pub(super) struct Tables {
    pub pairs: PairTable,
    pub contacts: ContactTable,
    /// Per species, the lubrication of a finite-size particle against the wall surface, where declared.
    pub wall_lubrication: Vec<Option<Lubrication>>,
}

/// One declared pair as every kind sees it.
struct Declared<'a> {
    key: &'a dyn Fn(&str) -> String,
    names: &'a [String; 2],
    si: usize,
    sj: usize,
    ri: f64,
    rj: f64,
    /// The centre distance at which the surfaces touch: the ranges are measured from there.
    offset: f64,
}

pub(super) fn tables(
    file: &SceneFile,
    species: &[Species],
    solvent: Option<usize>,
    kt: f64,
    c: &Check,
) -> Result<Tables, SimError> {
    let mut t = Tables {
        pairs: PairTable::new(species.len()),
        contacts: ContactTable::new(species.len()),
        wall_lubrication: vec![None; species.len()],
    };
    // Paper Eq. 8 for the solvent: its number density and the friction of its own DPD pair.
    let eq8 = solvent.and_then(|f| {
        let name = &file.species[f].name;
        file.pairs.iter().find_map(|p| match p {
            PairSection::Dpd {
                species: n, gamma, ..
            } if n[0] == *name && n[1] == *name => Some(solvent_viscosity(
                file.species[f].number_density.unwrap_or_default(),
                *gamma,
            )),
            _ => None,
        })
    });
    let mut declared: Vec<(&'static str, usize, usize)> = Vec::new();
    for (k, p) in file.pairs.iter().enumerate() {
        let key = |field: &str| format!("pairs[{k}].{field}");
        let names = p.species();
        let si = c.index(species, &key("species"), &names[0])?;
        let sj = c.index(species, &key("species"), &names[1])?;
        let kind = match p {
            PairSection::Dpd { .. } => "dpd",
            PairSection::DoubleLayer { .. } => "double-layer",
            PairSection::Lubrication { .. } => "lubrication",
        };
        let pair = (kind, si.min(sj), si.max(sj));
        if declared.contains(&pair) {
            return Err(c.bad(
                &key("species"),
                format!(
                    "{kind} between {} and {} declared twice",
                    names[0], names[1]
                ),
            ));
        }
        declared.push(pair);
        // The pair's stress columns are s_<a>_<b>_…: two different pairs must not share one (a_b + c and
        // a + b_c would be summed into one class without a word).
        let (a, b) = (si.min(sj), si.max(sj));
        let class = format!("{}_{}", species[a].name, species[b].name);
        if let Some((_, x, y)) = declared.iter().find(|(_, x, y)| {
            (*x, *y) != (a, b) && format!("{}_{}", species[*x].name, species[*y].name) == class
        }) {
            return Err(c.bad(
                &key("species"),
                format!(
                    "{} – {} and {} – {} would both be recorded as the stress class s_{class}_*: rename a \
                     species so that the names joined by `_` differ",
                    names[0], names[1], species[*x].name, species[*y].name
                ),
            ));
        }
        if species[si].frozen && species[sj].frozen {
            return Err(c.bad(
                &key("species"),
                format!(
                    "{} – {}: wall points are frozen, so a force between two of them never acts; remove this \
                     pair",
                    names[0], names[1]
                ),
            ));
        }
        let (ri, rj) = (species[si].radius, species[sj].radius);
        let offset = ri + rj;
        let d = Declared {
            key: &key,
            names,
            si,
            sj,
            ri,
            rj,
            offset,
        };
        match p {
            PairSection::Dpd {
                a, gamma, cutoff, ..
            } => dpd(&d, *a, *gamma, *cutoff, kt, &mut t, c)?,
            PairSection::DoubleLayer {
                f0, kappa, cutoff, ..
            } => double_layer(&d, *f0, *kappa, *cutoff, &mut t, c)?,
            PairSection::Lubrication {
                viscosity,
                activation,
                min_gap,
                fluctuations,
                ..
            } => {
                let noise_kt = if *fluctuations { kt } else { 0.0 };
                let lub = LubricationParameters {
                    viscosity: *viscosity,
                    eq8,
                    activation: *activation,
                    min_gap: *min_gap,
                    noise_kt,
                };
                lubrication(&d, &lub, species, file.walls.is_none(), &mut t, c)?
            }
        }
    }
    if t.pairs.max_range() == 0.0 {
        return Err(c.bad(
            "pairs",
            "no pair interaction is declared; an ideal gas needs no neighbour list".into(),
        ));
    }
    Ok(t)
}

/// DPD: never between two colloids (MODEL.md).
fn dpd(
    d: &Declared,
    a: f64,
    gamma: f64,
    cutoff: f64,
    kt: f64,
    t: &mut Tables,
    c: &Check,
) -> Result<(), SimError> {
    let (key, names, si, sj, ri, rj, offset) = (d.key, d.names, d.si, d.sj, d.ri, d.rj, d.offset);
    if ri > 0.0 && rj > 0.0 {
        return Err(c.bad(
            &key("species"),
            format!(
                "{} – {}: no DPD force acts between two colloids (MODEL.md); declare a \
                     double-layer and a lubrication pair instead",
                names[0], names[1]
            ),
        ));
    }
    if !a.is_finite() {
        return Err(c.bad(&key("a"), format!("must be finite, got {a}")));
    }
    if !(gamma.is_finite() && gamma >= 0.0) {
        return Err(c.bad(
            &key("gamma"),
            format!("must be non-negative and finite, got {gamma}"),
        ));
    }
    let cutoff = c.positive(&key("cutoff"), cutoff)?;
    t.pairs
        .set_dpd(si, sj, Dpd::new(a, gamma, kt, cutoff), offset);
    Ok(())
}

/// The double layer (paper Eq. 6): between finite-size species only.
fn double_layer(
    d: &Declared,
    f0: f64,
    kappa: f64,
    cutoff: f64,
    t: &mut Tables,
    c: &Check,
) -> Result<(), SimError> {
    let (key, names, si, sj, ri, rj, offset) = (d.key, d.names, d.si, d.sj, d.ri, d.rj, d.offset);
    if ri == 0.0 || rj == 0.0 {
        return Err(c.bad(
            &key("species"),
            format!(
                "the double layer acts between finite-size species (colloids); {} has radius 0",
                if ri == 0.0 { &names[0] } else { &names[1] }
            ),
        ));
    }
    let f0 = c.positive(&key("f0"), f0)?;
    let kappa = c.positive(&key("kappa"), kappa)?;
    let cutoff = c.positive(&key("cutoff"), cutoff)?;
    t.contacts
        .set_double_layer(si, sj, DoubleLayer::new(f0, kappa, cutoff), offset);
    Ok(())
}

/// The parameters of a lubrication pair as declared, with paper Eq. 8's viscosity where the scene has one.
struct LubricationParameters {
    viscosity: Option<f64>,
    eq8: Option<f64>,
    activation: f64,
    min_gap: f64,
    noise_kt: f64,
}

/// Squeeze lubrication (paper Eq. 7): between two finite-size species, or between one and the wall species,
/// where it acts against the wall surface.
fn lubrication(
    d: &Declared,
    p: &LubricationParameters,
    species: &[Species],
    no_walls: bool,
    t: &mut Tables,
    c: &Check,
) -> Result<(), SimError> {
    let (key, names, si, sj, ri, rj, offset) = (d.key, d.names, d.si, d.sj, d.ri, d.rj, d.offset);
    let noise_kt = p.noise_kt;
    let mu = match (p.viscosity, p.eq8) {
        (Some(mu), _) => c.positive(&key("viscosity"), mu)?,
        (None, Some(mu)) => mu,
        (None, None) => {
            return Err(c.bad(
                &key("viscosity"),
                "give the solvent viscosity: paper Eq. 8 needs a point species with a \
                     number_density and a DPD pair with itself"
                    .into(),
            ));
        }
    };
    let activation = c.positive(&key("activation"), p.activation)?;
    let min_gap = c.positive(&key("min_gap"), p.min_gap)?;
    let (wi, wj) = (species[si].frozen, species[sj].frozen);
    if ri > 0.0 && rj > 0.0 {
        let l = Lubrication::with_fluctuations(mu, ri, rj, activation, min_gap, noise_kt);
        t.contacts.set_lubrication(si, sj, l, offset);
    } else if (ri > 0.0 && wj) || (rj > 0.0 && wi) {
        // Against the wall surface, not its points: a sphere–plane gap.
        let (k, r) = if ri > 0.0 { (si, ri) } else { (sj, rj) };
        t.wall_lubrication[k] = Some(Lubrication::with_fluctuations(
            mu,
            r,
            f64::INFINITY,
            activation,
            min_gap,
            noise_kt,
        ));
    } else {
        return Err(c.bad(
            &key("species"),
            format!(
                "lubrication acts between two finite-size species, or between one and the wall \
                     species; {} – {} is neither{}",
                names[0],
                names[1],
                if no_walls {
                    " (the scene has no [walls] section, so no species is the wall)"
                } else {
                    ""
                }
            ),
        ));
    }
    Ok(())
}
