//! Which vector instruction sets the kernels may use: what the CPU has, unless the
//! environment sets `DPD_PAR_SCALAR` (any value: none) or `DPD_PAR_VECTOR=avx2` (AVX2 at
//! most, the AVX2 host's kernels on an AVX-512 host). Every vector kernel gives the bits of
//! its scalar code, so this changes speed only; the tests run each and compare.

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
        } else if avx2_cap() {
            Vector {
                avx512: false,
                ..host()
            }
        } else {
            host()
        }
    })
}

fn avx2_cap() -> bool {
    std::env::var_os("DPD_PAR_VECTOR").is_some_and(|v| v.eq_ignore_ascii_case("avx2"))
}

/// For the start-up report.
pub fn describe() -> &'static str {
    match name(vector()) {
        "none" if std::env::var_os("DPD_PAR_SCALAR").is_some() => "none (DPD_PAR_SCALAR is set)",
        "AVX2" if host().avx512 && avx2_cap() => "AVX2 (DPD_PAR_VECTOR=avx2 on an AVX-512F host)",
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

/// Why the AVX-512F kernels do not run here.
fn no_avx512_why() -> String {
    if host().avx512 {
        "DPD_PAR_SCALAR or DPD_PAR_VECTOR is set".to_string()
    } else {
        format!("the host has no AVX-512F (best: {})", host_best())
    }
}

/// For a test of kernels that exist for AVX-512F and for AVX2: the units it can run here
/// (each to be checked against scalar), with a line naming them and why any is skipped.
#[doc(hidden)]
pub fn vector_test(test: &str) -> Vector {
    let v = vector();
    let why = no_avx512_why();
    let what = match (v.avx512, v.avx2) {
        (true, true) => "AVX-512F and AVX2 against scalar".to_string(),
        (true, false) => "AVX-512F against scalar (AVX2 skipped: none)".to_string(),
        (false, true) => format!("AVX2 against scalar (AVX-512F skipped: {why})"),
        (false, false) => format!("skipped: no vector unit ({why})"),
    };
    report_test_path(test, &what);
    v
}
