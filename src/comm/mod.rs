//! Communication: a small [`Transport`] (the only code that calls MPI) and the four halo
//! verbs built on it in [`halo`]: exchange (migration), borders (ghost creation), forward
//! (ghost field refresh) and reverse (ghost rows back to their owners: Lowe-Andersen only;
//! owner-computes DPD forces need none).

pub mod halo;
pub mod local;
pub mod mpi_transport;

/// Message passing between the ranks of one run. All calls are collective over the run or
/// over a rank and its two x-neighbours; a single rank is its own neighbour.
pub trait Transport {
    fn rank(&self) -> usize;
    fn size(&self) -> usize;
    /// Sends `to_left` to the left neighbour and `to_right` to the right one, and receives
    /// what the neighbours sent this way: `from_right` is what the right neighbour sent left.
    fn shift(
        &self,
        to_left: &[f64],
        to_right: &[f64],
        from_left: &mut Vec<f64>,
        from_right: &mut Vec<f64>,
    );
    /// `shift` when each side already knows how much it will receive (the buffers' lengths):
    /// one message each way, no size exchange.
    fn shift_known(
        &self,
        to_left: &[f64],
        to_right: &[f64],
        from_left: &mut [f64],
        from_right: &mut [f64],
    );
    /// Element-wise sum over ranks, result on every rank.
    fn sum_f64(&self, buf: &mut [f64]);
    /// Element-wise maximum over ranks, result on every rank.
    fn max_i64(&self, buf: &mut [i64]);
    /// Element-wise integer sum over ranks, result on every rank. Exact and independent of
    /// the order of the ranks, so anything that feeds back into the trajectory (a
    /// controller's state, an adaptive force) reduces through this and stays the same bits
    /// on any rank count; a float sum would not.
    fn sum_i64(&self, buf: &mut [i64]);
    /// Concatenates every rank's `local` in rank order on rank 0 (`out` untouched elsewhere).
    fn gather_f64(&self, local: &[f64], out: &mut Vec<f64>);
    /// Rank 0's bytes to every rank.
    fn broadcast_bytes(&self, buf: &mut Vec<u8>);
    fn barrier(&self);
}
