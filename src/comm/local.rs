//! A single-process [`Transport`] without MPI: the rank is its own neighbour. The binary
//! uses it when no MPI launcher started it (no MPI_Init to pay for); unit tests and the
//! walls' bulk runs drive the engine with it too.

use super::Transport;

#[derive(Default)]
pub struct LocalTransport;

impl Transport for LocalTransport {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn shift(
        &self,
        to_left: &[f64],
        to_right: &[f64],
        from_left: &mut Vec<f64>,
        from_right: &mut Vec<f64>,
    ) {
        // What goes left arrives from the right, and vice versa.
        from_right.clear();
        from_right.extend_from_slice(to_left);
        from_left.clear();
        from_left.extend_from_slice(to_right);
    }
    fn shift_known(
        &self,
        to_left: &[f64],
        to_right: &[f64],
        from_left: &mut [f64],
        from_right: &mut [f64],
    ) {
        from_right.copy_from_slice(to_left);
        from_left.copy_from_slice(to_right);
    }
    fn sum_f64(&self, _buf: &mut [f64]) {}
    fn max_i64(&self, _buf: &mut [i64]) {}
    fn sum_i64(&self, _buf: &mut [i64]) {}
    fn gather_f64(&self, local: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(local);
    }
    fn broadcast_bytes(&self, _buf: &mut Vec<u8>) {}
    fn barrier(&self) {}
}
