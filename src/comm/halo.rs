//! The halo verbs, in the order one step calls them (see `sim.rs`):
//! - **exchange**: owned particles whose column now belongs to a neighbour move there;
//! - **borders**: each rank sends its first and last owned column to its neighbours, which
//!   append them as ghosts (left ghosts, then right ghosts); send ranges are remembered;
//! - **forward**: refresh ghost positions (and v~ for DPD) from their owners, every step
//!   between neighbour-list builds; for Lowe-Andersen also the ghost velocities;
//! - **reverse**: (Lowe-Andersen only) velocities a rank changed on ghosts go back to their
//!   owners; between the thermostat's two phases a reverse and a forward travel together
//!   (**settle**).
//!
//! Messages are flat `f64` words; integers travel as exact small values or raw bits. What a
//! migrating particle and a ghost carry is their record in `particles::record`.

use super::Transport;
use crate::domain::Decomposition;
use crate::particles::record::{Layout, Use};
use crate::particles::Particles;

/// A particle that moved further than one neighbouring slab in one step.
#[derive(Clone, Copy, Debug)]
pub struct LostParticle {
    pub id: u32,
    pub x: [f64; 3],
}

pub struct Halo {
    migrate: Layout,
    ghost: Layout,
    send_left: Vec<f64>,
    send_right: Vec<f64>,
    recv_left: Vec<f64>,
    recv_right: Vec<f64>,
    /// Owned ranges sent as ghosts to the left and to the right neighbour.
    pub sent_left: (usize, usize),
    pub sent_right: (usize, usize),
    /// Ghost ranges received from the left and the right neighbour.
    pub ghosts_left: (usize, usize),
    pub ghosts_right: (usize, usize),
}

impl Halo {
    /// The halo of particles whose observer payload is `extra_stride` words.
    pub fn new(extra_stride: usize) -> Self {
        Halo {
            migrate: Layout::new(Use::Migrate, extra_stride),
            ghost: Layout::new(Use::Ghost, extra_stride),
            send_left: Vec::new(),
            send_right: Vec::new(),
            recv_left: Vec::new(),
            recv_right: Vec::new(),
            sent_left: (0, 0),
            sent_right: (0, 0),
            ghosts_left: (0, 0),
            ghosts_right: (0, 0),
        }
    }

    /// Migration. Returns the first particle that could not be placed (it stays here; the
    /// caller turns it into an instability error after the collective calls completed).
    #[inline(never)]
    pub fn exchange(
        &mut self,
        t: &dyn Transport,
        p: &mut Particles,
        dec: &Decomposition,
    ) -> Option<LostParticle> {
        self.send_left.clear();
        self.send_right.clear();
        let mut lost = None;
        let (left, right) = (dec.left(), dec.right());
        let mut i = 0;
        while i < p.n_local {
            let owner = dec.owner(&p.x[i]);
            if owner == dec.rank {
                i += 1;
                continue;
            }
            let buf = if owner == left {
                &mut self.send_left
            } else if owner == right {
                &mut self.send_right
            } else {
                lost.get_or_insert(LostParticle {
                    id: p.id[i],
                    x: p.x[i],
                });
                i += 1;
                continue;
            };
            self.migrate.pack(p, i, None, buf);
            p.swap_remove_local(i);
        }
        t.shift(
            &self.send_left,
            &self.send_right,
            &mut self.recv_left,
            &mut self.recv_right,
        );
        for buf in [&self.recv_left, &self.recv_right] {
            for r in buf.chunks_exact(self.migrate.width) {
                self.migrate.push_owned(r, p);
            }
        }
        lost
    }

    /// Ghost creation. `first_col` and `last_col` are the owned index ranges of the first and
    /// last owned column (owned particles must be cell-sorted and ghosts cleared).
    #[inline(never)]
    pub fn borders(
        &mut self,
        t: &dyn Transport,
        p: &mut Particles,
        first_col: (usize, usize),
        last_col: (usize, usize),
    ) {
        debug_assert_eq!(p.n_local, p.x.len());
        self.sent_left = first_col;
        self.sent_right = last_col;
        for (buf, range) in [
            (&mut self.send_left, first_col),
            (&mut self.send_right, last_col),
        ] {
            buf.clear();
            self.ghost.pack_range(p, range, buf);
        }
        t.shift(
            &self.send_left,
            &self.send_right,
            &mut self.recv_left,
            &mut self.recv_right,
        );
        let a = p.n_total();
        self.ghost.push_ghosts(&self.recv_left, p);
        let b = p.n_total();
        self.ghost.push_ghosts(&self.recv_right, p);
        self.ghosts_left = (a, b);
        self.ghosts_right = (b, p.n_total());
    }

    /// Copies per-particle fields (x, and v~ when given) of the sent owned particles into
    /// their ghost copies, in one message each way.
    pub fn forward(
        &mut self,
        t: &dyn Transport,
        a: &mut [[f64; 3]],
        mut b: Option<&mut [[f64; 3]]>,
    ) {
        let w = if b.is_some() { 6 } else { 3 };
        self.send_left.clear();
        self.send_right.clear();
        for (buf, range) in [
            (&mut self.send_left, self.sent_left),
            (&mut self.send_right, self.sent_right),
        ] {
            for i in range.0..range.1 {
                buf.extend_from_slice(&a[i]);
                if let Some(b) = b.as_deref() {
                    buf.extend_from_slice(&b[i]);
                }
            }
        }
        // Ghost counts are known since borders, so no size exchange is needed.
        let (gl, gr) = (self.ghosts_left, self.ghosts_right);
        self.shift_sized(t, w * (gl.1 - gl.0), w * (gr.1 - gr.0));
        for (buf, range) in [
            (&self.recv_left, self.ghosts_left),
            (&self.recv_right, self.ghosts_right),
        ] {
            for (k, r) in buf.chunks_exact(w).enumerate() {
                let i = range.0 + k;
                a[i] = [r[0], r[1], r[2]];
                if let Some(b) = b.as_deref_mut() {
                    b[i] = [r[3], r[4], r[5]];
                }
            }
        }
    }
    /// The send buffers to the neighbours, receiving `left` and `right` words whose counts
    /// both sides know already (one message each way, no size exchange).
    fn shift_sized(&mut self, t: &dyn Transport, left: usize, right: usize) {
        self.recv_left.resize(left, 0.0);
        self.recv_right.resize(right, 0.0);
        t.shift_known(
            &self.send_left,
            &self.send_right,
            &mut self.recv_left,
            &mut self.recv_right,
        );
    }

    /// Owner velocities `owned` into `ghosts` (indexed by ghost number, i.e. particle index
    /// minus `n_local`), one message each way.
    pub fn forward_ghosts(
        &mut self,
        t: &dyn Transport,
        owned: &[[f64; 3]],
        ghosts: &mut [[f64; 3]],
        n_local: usize,
    ) {
        self.send_left.clear();
        self.send_right.clear();
        for row in &owned[self.sent_left.0..self.sent_left.1] {
            self.send_left.extend_from_slice(row);
        }
        for row in &owned[self.sent_right.0..self.sent_right.1] {
            self.send_right.extend_from_slice(row);
        }
        let (gl, gr) = (self.ghosts_left, self.ghosts_right);
        self.shift_sized(t, 3 * (gl.1 - gl.0), 3 * (gr.1 - gr.0));
        for (buf, range) in [(&self.recv_left, gl), (&self.recv_right, gr)] {
            for (k, r) in buf.chunks_exact(3).enumerate() {
                ghosts[range.0 + k - n_local] = [r[0], r[1], r[2]];
            }
        }
    }

    /// Reverse with a sum: fixed-point force rows of the ghosts go back to their owners and
    /// are added (integer sums, so the order does not matter). Rows travel as raw bits.
    pub fn reverse_sum(
        &mut self,
        t: &dyn Transport,
        ghosts: &[[i64; 3]],
        n_local: usize,
        owned: &mut [[i64; 3]],
    ) {
        let (gl, gr) = (self.ghosts_left, self.ghosts_right);
        for (buf, range) in [(&mut self.send_left, gl), (&mut self.send_right, gr)] {
            buf.clear();
            for row in &ghosts[range.0 - n_local..range.1 - n_local] {
                buf.extend(row.iter().map(|&q| f64::from_bits(q as u64)));
            }
        }
        let (sl, sr) = (self.sent_left, self.sent_right);
        self.shift_sized(t, 3 * (sl.1 - sl.0), 3 * (sr.1 - sr.0));
        for (buf, range) in [(&self.recv_left, sl), (&self.recv_right, sr)] {
            for (k, r) in buf.chunks_exact(3).enumerate() {
                for c in 0..3 {
                    owned[range.0 + k][c] += r[c].to_bits() as i64;
                }
            }
        }
    }

    /// Reverse of [`Halo::forward_ghosts`]: every ghost whose `changed` flag is set sends
    /// its value back, and the owner overwrites its own copy (exactly one copy of a particle
    /// is changed per Lowe-Andersen phase, so nothing is summed).
    pub fn reverse_changed(
        &mut self,
        t: &dyn Transport,
        ghosts: &[[f64; 3]],
        changed: &[bool],
        n_local: usize,
        owned: &mut [[f64; 3]],
    ) {
        let (gl, gr) = (self.ghosts_left, self.ghosts_right);
        for (buf, range) in [(&mut self.send_left, gl), (&mut self.send_right, gr)] {
            buf.clear();
            push_changed(buf, ghosts, changed, range.0 - n_local..range.1 - n_local);
        }
        // From the left comes what the left neighbour holds of our first column.
        let (sl, sr) = (self.sent_left, self.sent_right);
        self.shift_sized(t, 4 * (sl.1 - sl.0), 4 * (sr.1 - sr.0));
        for (buf, range) in [(&self.recv_left, sl), (&self.recv_right, sr)] {
            apply_changed(buf, &mut owned[range.0..range.1]);
        }
    }

    /// [`Halo::reverse_changed`] followed by [`Halo::forward_ghosts`], in one message each
    /// way: to a neighbour go the owned rows it holds as ghosts, then our ghost rows of its
    /// particles with their `changed` flags. Both reach the same values as the two verbs
    /// because exactly one copy of a particle (owned or ghost) changed: a changed ghost
    /// overwrites its owner, and an owner's row overwrites a ghost we left unchanged.
    pub fn settle_changed(
        &mut self,
        t: &dyn Transport,
        owned: &mut [[f64; 3]],
        ghosts: &mut [[f64; 3]],
        changed: &[bool],
        n_local: usize,
    ) {
        let (gl, gr, sl, sr) = (
            self.ghosts_left,
            self.ghosts_right,
            self.sent_left,
            self.sent_right,
        );
        for (buf, sent, ghost) in [
            (&mut self.send_left, sl, gl),
            (&mut self.send_right, sr, gr),
        ] {
            buf.clear();
            for row in &owned[sent.0..sent.1] {
                buf.extend_from_slice(row);
            }
            push_changed(buf, ghosts, changed, ghost.0 - n_local..ghost.1 - n_local);
        }
        // From the left: its rows of our left ghosts, then its copies of our first column.
        let len = |ghost: (usize, usize), sent: (usize, usize)| {
            3 * (ghost.1 - ghost.0) + 4 * (sent.1 - sent.0)
        };
        self.shift_sized(t, len(gl, sl), len(gr, sr));
        for (buf, ghost, sent) in [(&self.recv_left, gl, sl), (&self.recv_right, gr, sr)] {
            let (rows, copies) = buf.split_at(3 * (ghost.1 - ghost.0));
            for (k, r) in rows.chunks_exact(3).enumerate() {
                let g = ghost.0 - n_local + k;
                if !changed[g] {
                    ghosts[g] = [r[0], r[1], r[2]];
                }
            }
            apply_changed(copies, &mut owned[sent.0..sent.1]);
        }
    }
}

/// Rows (flag, v) of the ghosts `range` (ghost numbers), for [`apply_changed`] on the owner.
fn push_changed(
    buf: &mut Vec<f64>,
    ghosts: &[[f64; 3]],
    changed: &[bool],
    range: std::ops::Range<usize>,
) {
    for g in range {
        buf.push(changed[g] as u8 as f64);
        buf.extend_from_slice(&ghosts[g]);
    }
}

/// Rows (flag, v) of a neighbour's ghost copies onto their owned particles: a set flag
/// overwrites.
fn apply_changed(rows: &[f64], owned: &mut [[f64; 3]]) {
    for (o, r) in owned.iter_mut().zip(rows.chunks_exact(4)) {
        if r[0] != 0.0 {
            *o = [r[1], r[2], r[3]];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::local::LocalTransport;

    /// One rank, its own neighbour: six owned particles, columns (0, 1) and (4, 5) sent, so
    /// ghosts 6, 7 copy 4, 5 and ghosts 8, 9 copy 0, 1.
    fn one_rank() -> (Halo, Particles) {
        let mut p = Particles::with_capacity(10, 0);
        for i in 0..6u32 {
            let x = [i as f64, 0.0, 0.0];
            let v = [10.0 + i as f64, 0.0, 0.0];
            p.push_local(i, 0, u16::MAX, x, v, [0.0; 3], [0.0; 3], [0; 3], &[]);
        }
        let mut h = Halo::new(0);
        h.borders(&LocalTransport, &mut p, (0, 2), (4, 6));
        (h, p)
    }

    #[test]
    fn settle_gives_what_reverse_then_forward_give() {
        let t = LocalTransport;
        let (mut h, p) = one_rank();
        let n = p.n_local;
        let mut ghosts = vec![[0.0; 3]; 4];
        h.forward_ghosts(&t, &p.v, &mut ghosts, n);
        // One copy of each shared particle changes, or none: owned 0 and 4 here, the ghost
        // copies of 1 (ghost 9) and 5 (ghost 7); particle 2 and 3 are not shared.
        let mut owned = p.v.clone();
        owned[0] = [1.0, 2.0, 3.0];
        owned[4] = [4.0, 5.0, 6.0];
        ghosts[3] = [7.0, 8.0, 9.0];
        ghosts[1] = [-1.0, -2.0, -3.0];
        let changed = [false, true, false, true];
        let (mut o1, mut g1) = (owned.clone(), ghosts.clone());
        h.reverse_changed(&t, &g1, &changed, n, &mut o1);
        h.forward_ghosts(&t, &o1, &mut g1, n);
        let (mut o2, mut g2) = (owned.clone(), ghosts.clone());
        h.settle_changed(&t, &mut o2, &mut g2, &changed, n);
        assert_eq!(o1, o2);
        assert_eq!(g1, g2);
        assert_eq!(o2[1], [7.0, 8.0, 9.0]);
        assert_eq!(o2[5], [-1.0, -2.0, -3.0]);
        for (g, src) in [4, 5, 0, 1].into_iter().enumerate() {
            assert_eq!(g2[g], o2[src], "ghost {g} against its owner {src}");
        }
        assert_eq!(o2[0], [1.0, 2.0, 3.0]);
        assert_eq!(o2[4], [4.0, 5.0, 6.0]);
    }
}
