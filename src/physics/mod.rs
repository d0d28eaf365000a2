//! Physics kernels: pair forces, the pair loop, bonded forces, external forces, the integrator
//! and the initial state. Nothing here calls MPI or reads TOML.

pub mod bonded;
#[cfg(test)]
mod contract;
pub mod external;
pub mod init;
pub mod integrator;
pub mod lowe_andersen;
pub mod pair;
pub mod pair_avx2;
pub mod pair_loop;
pub mod pair_simd;
pub mod wall_force;
pub mod walls;
