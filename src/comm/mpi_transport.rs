//! [`Transport`] over MPI (rsmpi). Single-rank runs use the same code: the rank sends its
//! halo to itself.

use super::Transport;
use mpi::collective::SystemOperation;
use mpi::datatype::PartitionMut;
use mpi::point_to_point::send_receive_into_with_tags;
use mpi::request::WaitGuard;
use mpi::topology::{Process, SimpleCommunicator};
use mpi::traits::*;
use mpi::Count;

const TAG_LEFTWARD: i32 = 11;
const TAG_RIGHTWARD: i32 = 12;

pub struct MpiTransport {
    world: SimpleCommunicator,
    rank: usize,
    size: usize,
    // Send copies for reductions, reused so the step loop does not allocate.
    scratch_f: std::cell::RefCell<Vec<f64>>,
    scratch_i: std::cell::RefCell<Vec<i64>>,
}

impl MpiTransport {
    pub fn new(world: SimpleCommunicator) -> Self {
        let rank = world.rank() as usize;
        let size = world.size() as usize;
        MpiTransport {
            world,
            rank,
            size,
            scratch_f: Default::default(),
            scratch_i: Default::default(),
        }
    }

    pub fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    /// The x-neighbours (left, right); a single rank is its own neighbour.
    fn neighbours(&self) -> (Process<'_>, Process<'_>) {
        let at = |r: usize| self.world.process_at_rank(r as i32);
        (
            at((self.rank + self.size - 1) % self.size),
            at((self.rank + 1) % self.size),
        )
    }

    /// An element-wise integer reduction: exact, so any order of the ranks gives the same.
    fn reduce_i64(&self, buf: &mut [i64], op: SystemOperation) {
        if self.size == 1 {
            return;
        }
        let mut send = self.scratch_i.borrow_mut();
        send.clear();
        send.extend_from_slice(buf);
        self.world.all_reduce_into(&send[..], buf, op);
    }
}

impl Transport for MpiTransport {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn shift(
        &self,
        to_left: &[f64],
        to_right: &[f64],
        from_left: &mut Vec<f64>,
        from_right: &mut Vec<f64>,
    ) {
        let (left, right) = self.neighbours();
        // Sizes first, so the receive buffers can be sized (capacity is kept between steps).
        let mut n_from_right: u64 = 0;
        let mut n_from_left: u64 = 0;
        send_receive_into_with_tags(
            &(to_left.len() as u64),
            &left,
            TAG_LEFTWARD,
            &mut n_from_right,
            &right,
            TAG_LEFTWARD,
        );
        send_receive_into_with_tags(
            &(to_right.len() as u64),
            &right,
            TAG_RIGHTWARD,
            &mut n_from_left,
            &left,
            TAG_RIGHTWARD,
        );
        from_left.clear();
        from_left.resize(n_from_left as usize, 0.0);
        from_right.clear();
        from_right.resize(n_from_right as usize, 0.0);
        self.shift_known(to_left, to_right, from_left, from_right);
    }

    fn shift_known(
        &self,
        to_left: &[f64],
        to_right: &[f64],
        from_left: &mut [f64],
        from_right: &mut [f64],
    ) {
        let (left, right) = self.neighbours();
        mpi::request::scope(|scope| {
            let _r1 = WaitGuard::from(right.immediate_receive_into_with_tag(
                scope,
                &mut from_right[..],
                TAG_LEFTWARD,
            ));
            let _r2 = WaitGuard::from(left.immediate_receive_into_with_tag(
                scope,
                &mut from_left[..],
                TAG_RIGHTWARD,
            ));
            let _s1 = WaitGuard::from(left.immediate_send_with_tag(scope, to_left, TAG_LEFTWARD));
            let _s2 =
                WaitGuard::from(right.immediate_send_with_tag(scope, to_right, TAG_RIGHTWARD));
        });
    }

    fn sum_f64(&self, buf: &mut [f64]) {
        if self.size == 1 {
            return;
        }
        let mut send = self.scratch_f.borrow_mut();
        send.clear();
        send.extend_from_slice(buf);
        self.world
            .all_reduce_into(&send[..], buf, SystemOperation::sum());
    }

    fn max_i64(&self, buf: &mut [i64]) {
        self.reduce_i64(buf, SystemOperation::max());
    }

    fn sum_i64(&self, buf: &mut [i64]) {
        self.reduce_i64(buf, SystemOperation::sum());
    }

    fn gather_f64(&self, local: &[f64], out: &mut Vec<f64>) {
        let root = self.world.process_at_rank(0);
        let n = local.len() as Count;
        if self.rank == 0 {
            let mut counts = vec![0 as Count; self.size];
            root.gather_into_root(&n, &mut counts[..]);
            let displs: Vec<Count> = counts
                .iter()
                .scan(0, |acc, &c| {
                    let d = *acc;
                    *acc += c;
                    Some(d)
                })
                .collect();
            let total: Count = counts.iter().sum();
            out.clear();
            out.resize(total as usize, 0.0);
            let mut part = PartitionMut::new(&mut out[..], counts, &displs[..]);
            root.gather_varcount_into_root(local, &mut part);
        } else {
            root.gather_into(&n);
            root.gather_varcount_into(local);
        }
    }

    fn broadcast_bytes(&self, buf: &mut Vec<u8>) {
        let root = self.world.process_at_rank(0);
        let mut n = buf.len() as u64;
        root.broadcast_into(&mut n);
        buf.resize(n as usize, 0);
        // An empty buffer has a dangling pointer that MPI rejects; nothing to send anyway.
        if n > 0 {
            root.broadcast_into(&mut buf[..]);
        }
    }

    fn barrier(&self) {
        self.world.barrier();
    }
}
