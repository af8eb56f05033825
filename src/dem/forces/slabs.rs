//! The slab decomposition of the particles (module docs of `forces`).

use crate::dem::neighbor::NeighborList;

/// Contiguous particle ranges of whole cell layers, balanced by particle count; a multiple of 3 of
/// them (or one, for small systems).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Slabs {
    /// Slab s holds particles bounds[s]..bounds[s + 1].
    pub bounds: Vec<usize>,
}

/// Particles per slab to aim at: big enough that a slab's work dwarfs a task's overhead.
const SLAB_TARGET: usize = 2048;

impl Slabs {
    /// Decompose along the slowest-varying cell axis (z: cells are sorted z-major).
    pub fn new(nl: &NeighborList, n: usize) -> Slabs {
        let layers = nl.ncell[2];
        let per_layer = nl.ncell[0] * nl.ncell[1];
        let wanted = (n / SLAB_TARGET).min(layers / 2);
        let count = wanted / 3 * 3;
        if count < 3 || nl.cell_start.len() < layers * per_layer + 1 {
            return Slabs { bounds: vec![0, n] };
        }
        let mut bounds = vec![0usize];
        let mut prev_layer = 0usize;
        for s in 1..count {
            let target = s * n / count;
            // Every slab spans at least one layer; leave one for each slab still to come.
            let max_layer = layers - (count - s);
            let mut l = prev_layer + 1;
            while l < max_layer && (nl.cell_start[l * per_layer] as usize) < target {
                l += 1;
            }
            bounds.push(nl.cell_start[l * per_layer] as usize);
            prev_layer = l;
        }
        bounds.push(n);
        Slabs { bounds }
    }

    pub fn len(&self) -> usize {
        self.bounds.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
