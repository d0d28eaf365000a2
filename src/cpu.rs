//! Which vector instruction sets the kernels may use: what the CPU has, unless the
//! environment sets `DPD_PAR_SCALAR` (any value). Every vector kernel gives the bits of its
//! scalar code, so this changes speed only; the tests run both and compare.

use std::sync::OnceLock;

/// The vector units the kernels use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Vector {
    pub avx2: bool,
    /// AVX-512F with POPCNT.
    pub avx512: bool,
}

/// Detected once per process.
pub fn vector() -> Vector {
    static V: OnceLock<Vector> = OnceLock::new();
    *V.get_or_init(|| {
        let none = Vector {
            avx2: false,
            avx512: false,
        };
        if std::env::var_os("DPD_PAR_SCALAR").is_some() {
            return none;
        }
        #[cfg(target_arch = "x86_64")]
        {
            Vector {
                avx2: std::is_x86_feature_detected!("avx2"),
                avx512: std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("popcnt"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        none
    })
}

/// For the start-up report.
pub fn describe() -> &'static str {
    let v = vector();
    if v.avx512 {
        "AVX-512F"
    } else if v.avx2 {
        "AVX2"
    } else if std::env::var_os("DPD_PAR_SCALAR").is_some() {
        "none (DPD_PAR_SCALAR is set)"
    } else {
        "none"
    }
}
