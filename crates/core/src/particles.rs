/// Particle state as a structure of arrays, one `Vec` per component, so that the integrator's loops vectorise
/// and the pair loop touches only the components it needs.
///
/// The order of particles is internal: the neighbour list re-sorts them by cell. Everything that leaves the
/// engine is keyed by `id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub id: Vec<u32>,
    pub species: Vec<u16>,
    pub pos: [Vec<f64>; 3],
    pub vel: [Vec<f64>; 3],
    pub force: [Vec<f64>; 3],
}

impl Particles {
    pub fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        Self {
            id: Vec::with_capacity(n),
            species: Vec::with_capacity(n),
            pos: [v(), v(), v()],
            vel: [v(), v(), v()],
            force: [v(), v(), v()],
        }
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    pub fn push(&mut self, id: u32, species: u16, pos: [f64; 3], vel: [f64; 3]) {
        self.id.push(id);
        self.species.push(species);
        for a in 0..3 {
            self.pos[a].push(pos[a]);
            self.vel[a].push(vel[a]);
            self.force[a].push(0.0);
        }
    }

    /// Reorders every array so that new index `k` holds the particle previously at `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        debug_assert_eq!(order.len(), self.len());
        permute_vec(&mut self.id, order);
        permute_vec(&mut self.species, order);
        for a in 0..3 {
            permute_vec(&mut self.pos[a], order);
            permute_vec(&mut self.vel[a], order);
            permute_vec(&mut self.force[a], order);
        }
    }

    /// Internal indices listed in increasing `id`, for output in a stable order.
    pub fn order_by_id(&self) -> Vec<u32> {
        let mut idx: Vec<u32> = (0..self.len() as u32).collect();
        idx.sort_unstable_by_key(|&k| self.id[k as usize]);
        idx
    }
}

fn permute_vec<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
    use rayon::prelude::*;
    // Each slot is written from its own source index, so the parallel result is the sequential one.
    let permuted: Vec<T> = order
        .par_iter()
        .with_min_len(4096)
        .map(|&k| v[k as usize])
        .collect();
    *v = permuted;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_moves_every_component_together() {
        let mut p = Particles::default();
        for k in 0..4u32 {
            let f = k as f64;
            p.push(10 + k, k as u16, [f, f + 0.1, f + 0.2], [-f, -f, -f]);
        }
        p.permute(&[2, 0, 3, 1]);
        assert_eq!(p.id, vec![12, 10, 13, 11]);
        assert_eq!(p.species, vec![2, 0, 3, 1]);
        assert_eq!(p.pos[1], vec![2.1, 0.1, 3.1, 1.1]);
        assert_eq!(p.vel[0], vec![-2.0, -0.0, -3.0, -1.0]);
        assert_eq!(p.order_by_id(), vec![1, 3, 0, 2]);
    }
}
