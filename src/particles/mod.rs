//! Contiguous particle arrays (structure of arrays), owned particles first, ghosts after.
//!
//! Owned particles are kept sorted by extended-grid cell, so a cell is one index range and a
//! boundary column is one contiguous run for the halo messages. Which fields travel where
//! (migration, ghosts, checkpoints, snapshots) is declared once, in [`record`].

pub mod record;

/// Marks a particle that belongs to no rigid body.
pub const NO_BODY: u16 = u16::MAX;

#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Owned particles are `0..n_local`; ghosts follow (only id, species, body, x, vt are valid).
    pub n_local: usize,
    pub id: Vec<u32>,
    pub species: Vec<u16>,
    pub x: Vec<[f64; 3]>,
    /// Velocity predictor v~ of the modified velocity-Verlet; for ghosts the forwarded value.
    pub vt: Vec<[f64; 3]>,
    pub body: Vec<u16>,
    // Owned-only fields:
    pub v: Vec<[f64; 3]>,
    pub f: Vec<[f64; 3]>,
    pub image: Vec<[i32; 3]>,
    /// Per-particle payload that moves with the particle (MSD origins); `extra_stride` each.
    pub extra: Vec<f64>,
    pub extra_stride: usize,
}

/// Reusable buffers for reordering, so sorting allocates nothing once warmed up.
#[derive(Default)]
pub struct SortScratch {
    pub cell_of: Vec<u32>,
    pub order: Vec<u32>,
    pub count: Vec<u32>,
    cursor: Vec<u32>,
    id: Vec<u32>,
    species: Vec<u16>,
    body: Vec<u16>,
    v3: Vec<[f64; 3]>,
    i3: Vec<[i32; 3]>,
    extra: Vec<f64>,
}

impl Particles {
    pub fn with_capacity(n: usize, extra_stride: usize) -> Self {
        Particles {
            n_local: 0,
            id: Vec::with_capacity(n),
            species: Vec::with_capacity(n),
            x: Vec::with_capacity(n),
            vt: Vec::with_capacity(n),
            body: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            f: Vec::with_capacity(n),
            image: Vec::with_capacity(n),
            extra: Vec::with_capacity(n * extra_stride),
            extra_stride,
        }
    }

    pub fn n_total(&self) -> usize {
        self.x.len()
    }

    /// Drops ghosts, keeping owned particles.
    pub fn clear_ghosts(&mut self) {
        let n = self.n_local;
        self.id.truncate(n);
        self.species.truncate(n);
        self.body.truncate(n);
        self.x.truncate(n);
        self.vt.truncate(n);
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push_local(
        &mut self,
        id: u32,
        species: u16,
        body: u16,
        x: [f64; 3],
        v: [f64; 3],
        vt: [f64; 3],
        f: [f64; 3],
        image: [i32; 3],
        extra: &[f64],
    ) {
        debug_assert_eq!(self.n_local, self.x.len(), "ghosts must be cleared first");
        debug_assert_eq!(extra.len(), self.extra_stride);
        self.id.push(id);
        self.species.push(species);
        self.body.push(body);
        self.x.push(x);
        self.v.push(v);
        self.vt.push(vt);
        self.f.push(f);
        self.image.push(image);
        self.extra.extend_from_slice(extra);
        self.n_local += 1;
    }

    /// Removes owned particle `i` by moving the last owned one into its slot.
    pub fn swap_remove_local(&mut self, i: usize) {
        debug_assert_eq!(self.n_local, self.x.len());
        self.id.swap_remove(i);
        self.species.swap_remove(i);
        self.body.swap_remove(i);
        self.x.swap_remove(i);
        self.v.swap_remove(i);
        self.vt.swap_remove(i);
        self.f.swap_remove(i);
        self.image.swap_remove(i);
        let s = self.extra_stride;
        if s > 0 {
            let last = self.n_local - 1;
            if i != last {
                let (head, tail) = self.extra.split_at_mut(last * s);
                head[i * s..(i + 1) * s].copy_from_slice(&tail[..s]);
            }
            self.extra.truncate(last * s);
        }
        self.n_local -= 1;
    }

    /// Reorders owned particles by `key` (a counting sort, stable), e.g. by cell index.
    /// `key` values must be below `n_keys`. Fills `scratch.count` with the key histogram's
    /// exclusive prefix sum (start of each key), length `n_keys + 1`.
    pub fn sort_by_key(&mut self, n_keys: usize, s: &mut SortScratch) {
        let n = self.n_local;
        counting_order(
            &s.cell_of[..n],
            n_keys,
            &mut s.count,
            &mut s.cursor,
            &mut s.order,
        );
        let order = &s.order;
        // Destructured in full, so a new field cannot be forgotten here; a field added here
        // also belongs in `swap_remove_local`, `push_local` and `record::SCHEMA`.
        let Particles {
            n_local: _,
            id,
            species,
            x,
            vt,
            body,
            v,
            f,
            image,
            extra,
            extra_stride,
        } = self;
        permute(id, order, &mut s.id);
        permute(species, order, &mut s.species);
        permute(body, order, &mut s.body);
        permute(x, order, &mut s.v3);
        permute(v, order, &mut s.v3);
        permute(vt, order, &mut s.v3);
        permute(f, order, &mut s.v3);
        permute(image, order, &mut s.i3);
        let st = *extra_stride;
        if st > 0 {
            s.extra.clear();
            for &src in order.iter() {
                let a = src as usize * st;
                s.extra.extend_from_slice(&extra[a..a + st]);
            }
            std::mem::swap(extra, &mut s.extra);
        }
    }
}

/// Stable counting sort of `keys` (each below `n_keys`): `start[k]` is the first slot of key
/// k (`n_keys + 1` entries, the last the total) and `order[slot]` the index sorted there.
/// `cursor` is scratch; nothing allocates once the vectors have grown.
pub fn counting_order(
    keys: &[u32],
    n_keys: usize,
    start: &mut Vec<u32>,
    cursor: &mut Vec<u32>,
    order: &mut Vec<u32>,
) {
    start.clear();
    start.resize(n_keys + 1, 0);
    for &c in keys {
        start[c as usize + 1] += 1;
    }
    for k in 0..n_keys {
        start[k + 1] += start[k];
    }
    cursor.clear();
    cursor.extend_from_slice(&start[..n_keys]);
    order.clear();
    order.resize(keys.len(), 0);
    for (src, &c) in keys.iter().enumerate() {
        let slot = &mut cursor[c as usize];
        order[*slot as usize] = src as u32;
        *slot += 1;
    }
}

/// `data = data[order]` through a scratch vector (swapped in, so no copy back).
fn permute<T: Copy>(data: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(order.iter().map(|&i| data[i as usize]));
    std::mem::swap(data, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sort_by_key_is_stable_and_keeps_fields_together() {
        let mut p = Particles::with_capacity(8, 2);
        let keys = [3u32, 1, 3, 0, 1];
        for (i, _) in keys.iter().enumerate() {
            let f = i as f64;
            p.push_local(
                i as u32,
                0,
                NO_BODY,
                [f; 3],
                [f; 3],
                [f; 3],
                [f; 3],
                [i as i32; 3],
                &[f, -f],
            );
        }
        let mut s = SortScratch::default();
        s.cell_of.extend_from_slice(&keys);
        p.sort_by_key(4, &mut s);
        assert_eq!(p.id, vec![3, 1, 4, 0, 2]);
        for i in 0..5 {
            let f = p.id[i] as f64;
            assert_eq!(p.x[i], [f; 3]);
            assert_eq!(&p.extra[2 * i..2 * i + 2], &[f, -f]);
        }
        assert_eq!(&s.count[..5], &[0, 1, 3, 3, 5]);
    }

    #[test]
    fn swap_remove_moves_extra() {
        let mut p = Particles::with_capacity(4, 1);
        for i in 0..3 {
            p.push_local(
                i,
                0,
                NO_BODY,
                [0.0; 3],
                [0.0; 3],
                [0.0; 3],
                [0.0; 3],
                [0; 3],
                &[i as f64],
            );
        }
        p.swap_remove_local(0);
        assert_eq!(p.id, vec![2, 1]);
        assert_eq!(p.extra, vec![2.0, 1.0]);
    }
}
