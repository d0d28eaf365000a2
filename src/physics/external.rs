//! External (body) forces, added to the pair force of each free particle after the pair loop.

/// A constant body force per species, plus the reverse-Poiseuille forcing (+g x for
/// z < Lz/2, -g x above; physics.md) on free particles.
#[derive(Clone, Debug)]
pub struct ExternalForces {
    per_species: Vec<[f64; 3]>,
    reverse_poiseuille: Option<(f64, f64)>,
    any: bool,
}

impl ExternalForces {
    /// `g_half` = (g, Lz / 2).
    pub fn new(per_species: Vec<[f64; 3]>, frozen: &[bool], g_half: Option<(f64, f64)>) -> Self {
        let per_species: Vec<[f64; 3]> = per_species
            .into_iter()
            .zip(frozen)
            .map(|(f, &fr)| if fr { [0.0; 3] } else { f })
            .collect();
        let any = g_half.is_some() || per_species.iter().any(|f| f.iter().any(|&c| c != 0.0));
        ExternalForces {
            per_species,
            reverse_poiseuille: g_half,
            any,
        }
    }

    pub fn is_active(&self) -> bool {
        self.any
    }

    /// Force on a free particle of `species` at `x`.
    #[inline(always)]
    pub fn at(&self, species: usize, x: &[f64; 3], frozen: bool) -> [f64; 3] {
        let mut f = self.per_species[species];
        if let (Some((g, half)), false) = (self.reverse_poiseuille, frozen) {
            f[0] += if x[2] < half { g } else { -g };
        }
        f
    }
}
