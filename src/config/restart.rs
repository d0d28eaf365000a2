//! What a restart may change: the resolved scene of the checkpoint against the scene now.
//! Only keys that leave the trajectory and the observers' layout alone may differ: how long
//! the run goes on (`run.steps`), where and how often it writes (`output.*`), how often it
//! samples (`observe.every`), and how often the slabs are balanced (`run.balance_every`).
//! Everything else is the same or the restart is refused, naming the first key that differs.

use toml::Value;

/// Keys that may differ, as dotted paths; a path ending in `.*` covers its whole table.
const MAY_CHANGE: [&str; 4] = [
    "run.steps",
    "output.*",
    "observe.every",
    "run.balance_every",
];

/// Compares the checkpoint's resolved scene (`then`) with this run's (`now`). A plain key
/// that only `now` has, inside a table both have, is a key newer than the checkpoint: it is
/// allowed and returned, so the caller can say so. Any other difference is an error naming
/// the key and both values.
pub fn compare(then: &str, now: &str) -> Result<Vec<String>, String> {
    let parse = |text: &str, what: &str| {
        text.parse::<toml::Table>()
            .map_err(|e| format!("the {what} scene does not parse: {e}"))
    };
    let (a, b) = (parse(then, "checkpoint's")?, parse(now, "current")?);
    let mut newer = Vec::new();
    walk("", &a, &b, &mut newer)?;
    Ok(newer)
}

fn may_change(path: &str) -> bool {
    MAY_CHANGE.iter().any(|k| match k.strip_suffix(".*") {
        Some(table) => path == table || path.starts_with(&format!("{table}.")),
        None => path == *k,
    })
}

fn walk(
    prefix: &str,
    a: &toml::Table,
    b: &toml::Table,
    newer: &mut Vec<String>,
) -> Result<(), String> {
    let path = |k: &str| match prefix {
        "" => k.to_string(),
        p => format!("{p}.{k}"),
    };
    for (k, va) in a {
        let p = path(k);
        if may_change(&p) {
            continue;
        }
        match (va, b.get(k)) {
            (_, None) => {
                return Err(format!(
                    "key '{p}' = {} in the checkpoint is not in the scene",
                    show(va)
                ))
            }
            (Value::Table(ta), Some(Value::Table(tb))) => walk(&p, ta, tb, newer)?,
            (Value::Array(xa), Some(Value::Array(xb)))
                if xa.len() == xb.len() && is_array_of_tables(va) =>
            {
                for (i, (ea, eb)) in xa.iter().zip(xb).enumerate() {
                    if let (Value::Table(ta), Value::Table(tb)) = (ea, eb) {
                        walk(&format!("{p}[{i}]"), ta, tb, newer)?;
                    } else if ea != eb {
                        return Err(format!("key '{p}[{i}]' differs from the checkpoint's"));
                    }
                }
            }
            (va, Some(vb)) if va != vb => {
                return Err(format!(
                    "key '{p}' = {} differs from the checkpoint's {}",
                    show(vb),
                    show(va)
                ))
            }
            _ => {}
        }
    }
    for (k, vb) in b {
        let p = path(k);
        if a.contains_key(k) || may_change(&p) {
            continue;
        }
        if prefix.is_empty() || matches!(vb, Value::Table(_)) || is_array_of_tables(vb) {
            return Err(format!("'{p}' is in the scene but not in the checkpoint"));
        }
        newer.push(format!("{p} = {}", show(vb)));
    }
    Ok(())
}

fn is_array_of_tables(v: &Value) -> bool {
    matches!(v, Value::Array(a) if a.iter().any(|x| matches!(x, Value::Table(_))))
}

/// A value as the scene would spell it, tables shortened.
fn show(v: &Value) -> String {
    match v {
        Value::Table(_) => "(a table)".into(),
        v => v.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const THEN: &str = "box_length = [10.0, 10.0, 10.0]\n[[species]]\na = 25.0\n\
                        [run]\ndt = 0.01\nsteps = 100\nseed = 3\n\
                        [output]\nfile = \"a.h5\"\n[observe]\nevery = 10\n[walls]\nshear_gain = 1.0\n";

    #[test]
    fn steps_output_and_sampling_may_change() {
        let now = THEN
            .replace("steps = 100", "steps = 900")
            .replace("a.h5", "b.h5")
            .replace("every = 10", "every = 20");
        assert_eq!(compare(THEN, &now), Ok(vec![]));
    }

    #[test]
    fn anything_else_is_refused_by_name() {
        for (from, to, key) in [
            (
                "dt = 0.01",
                "dt = 0.005",
                "'run.dt' = 0.005 differs from the checkpoint's 0.01",
            ),
            ("seed = 3", "seed = 4", "'run.seed'"),
            ("[10.0, 10.0, 10.0]", "[12.0, 10.0, 10.0]", "'box_length'"),
            (
                "a = 25.0",
                "a = 30.0",
                "'species[0].a' = 30.0 differs from the checkpoint's 25.0",
            ),
            (
                "shear_gain = 1.0\n",
                "",
                "'walls.shear_gain' = 1.0 in the checkpoint is not in",
            ),
        ] {
            let e = compare(THEN, &THEN.replace(from, to)).unwrap_err();
            assert!(e.contains(key), "{e}");
        }
        let walled_now = format!("{THEN}[reference]\nradius = 0.2\n");
        assert!(compare(THEN, &walled_now)
            .unwrap_err()
            .contains("'reference' is in the scene"));
    }

    #[test]
    fn a_key_newer_than_the_checkpoint_is_allowed_and_named() {
        let now = THEN.replace(
            "shear_gain = 1.0\n",
            "shear_gain = 1.0\nslip_length = 0.0\n",
        );
        assert_eq!(
            compare(THEN, &now),
            Ok(vec!["walls.slip_length = 0.0".to_string()])
        );
    }
}
