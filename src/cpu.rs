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
        if std::env::var_os("DPD_PAR_SCALAR").is_some() {
            Vector {
                avx2: false,
                avx512: false,
            }
        } else {
            host()
        }
    })
}

/// For the start-up report.
pub fn describe() -> &'static str {
    match name(vector()) {
        "none" if std::env::var_os("DPD_PAR_SCALAR").is_some() => "none (DPD_PAR_SCALAR is set)",
        n => n,
    }
}

fn name(v: Vector) -> &'static str {
    if v.avx512 {
        "AVX-512F"
    } else if v.avx2 {
        "AVX2"
    } else {
        "none"
    }
}

/// What the host has, whatever `DPD_PAR_SCALAR` says: the tests of the vector kernels use it
/// to say which of them they ran.
pub fn host() -> Vector {
    #[cfg(target_arch = "x86_64")]
    {
        Vector {
            avx2: std::is_x86_feature_detected!("avx2"),
            avx512: std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("popcnt"),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    Vector {
        avx2: false,
        avx512: false,
    }
}

/// The host's best unit, named as the start-up report names it.
pub fn host_best() -> &'static str {
    name(host())
}

/// A vector test's line `vector path: <test>: <what ran>` on standard error, written past
/// the test harness's capture (it takes only the print macros) so `scripts/test.sh` lists
/// every vector test with what it exercised on this host.
#[doc(hidden)]
pub fn report_test_path(test: &str, what: &str) {
    use std::io::Write;
    let line = format!("vector path: {test}: {what}\n");
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}

/// For a test of AVX-512 kernels: true (and the line says so) when they can run here,
/// false with a "skipped" line naming the host's best unit otherwise.
#[doc(hidden)]
pub fn avx512_test(test: &str) -> bool {
    if vector().avx512 {
        report_test_path(test, "AVX-512F against scalar");
        true
    } else {
        let why = if host().avx512 {
            "DPD_PAR_SCALAR is set".to_string()
        } else {
            format!("the host has no AVX-512F (best: {})", host_best())
        };
        report_test_path(test, &format!("skipped: {why}"));
        false
    }
}
