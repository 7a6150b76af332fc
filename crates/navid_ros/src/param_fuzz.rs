//! Bad parameter values, for every node's parameter fuzz test: for each declared parameter the
//! boundary and nonsense values an operator can type (NaN, ±inf, 0, negative, huge, the wrong
//! type), plus an unknown key. A node passes when each value is either refused by
//! [`params::load`](crate::params::load) with a message that names the key, or accepted and the
//! node's core then starts and answers a frame — within a time bound, without a panic.

use std::sync::mpsc;
use std::time::Duration;

use serde_yaml::Value;

use crate::diagnostics::panic_message;
use crate::params::{self, NodeParameters, ParamError};

/// One `-p key:=value` to try.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Case {
    pub key: String,
    pub value: String,
}

/// What a case did.
#[derive(Debug)]
pub enum Outcome {
    /// Refused at load, or by the core at start-up, with a message naming the key.
    Refused(String),
    /// Accepted, and the node's core started and answered.
    Ran,
}

/// Values that are wrong for a parameter whose default is `default`, as typed after `:=`.
pub fn bad_values(default: &Value) -> Vec<String> {
    let v = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    match default {
        Value::Number(n) if n.is_f64() => {
            v(&[".nan", ".inf", "-.inf", "0", "-1", "1e-300", "1e300", "-1e300", "text", "[1.0]"])
        }
        Value::Number(_) => v(&["0", "-1", "9223372036854775807", "-9223372036854775808", "1.5", "text"]),
        Value::Bool(_) => v(&["2", "text"]),
        Value::String(_) => v(&["''", "no_such_value", "1"]),
        Value::Sequence(items) => match items.first() {
            Some(Value::Number(n)) if n.is_f64() => v(&["[]", "[.nan]", "[1e300, -1e300]", "[.inf]", "[text]", "1.0"]),
            Some(Value::Number(_)) => v(&["[]", "[-1]", "[9223372036854775807]", "[text]"]),
            _ => v(&["[.nan]", "[1e300, -1e300, 0, 0, 0, 0]", "[text]", "1.0"]),
        },
        _ => v(&["text", ".nan"]),
    }
}

/// Every case for the parameter struct `T`: each declared parameter with each of its bad values,
/// then one key the node does not declare. `base` (what the node needs to start at all, such as
/// a world file) must load.
pub fn cases<T: NodeParameters>(base: &[(String, String)]) -> Result<Vec<Case>, ParamError> {
    let loaded = params::load::<T>("/fuzz", &[], base)?;
    let mut out = Vec::new();
    for (key, default) in &loaded.flat {
        if key == params::USE_SIM_TIME {
            continue;
        }
        for value in bad_values(default) {
            out.push(Case { key: key.clone(), value });
        }
    }
    out.push(Case { key: "no_such_parameter".into(), value: "1".into() });
    Ok(out)
}

/// Run one case: load it over the defaults plus `base` overrides; if accepted, hand the values to
/// `exercise` (start the node's core and give it a frame) on its own thread, which must return
/// within `limit` without panicking. `Err` says what went wrong, naming the case.
pub fn run_case<T, F>(case: &Case, base: &[(String, String)], limit: Duration, exercise: F) -> Result<Outcome, String>
where
    T: NodeParameters + Send + 'static,
    F: FnOnce(T) -> Result<(), String> + Send + 'static,
{
    let what = format!("{}:={}", case.key, case.value);
    let mut overrides = base.to_vec();
    overrides.push((case.key.clone(), case.value.clone()));
    let values = match params::load::<T>("/fuzz", &[], &overrides) {
        Err(e) => {
            let message = e.to_string();
            let named = match &e {
                ParamError::Invalid { key, .. } | ParamError::Unknown { key, .. } => key == &case.key,
                ParamError::File { .. } => false,
            };
            return if named {
                Ok(Outcome::Refused(message))
            } else {
                Err(format!("{what}: refused without naming the key: {message}"))
            };
        }
        Ok(loaded) => loaded.values,
    };
    quiet_fuzz_panics();
    let (tx, rx) = mpsc::channel();
    let spawned = std::thread::Builder::new().name(format!("{THREAD_PREFIX}{}", case.key)).spawn(move || {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| exercise(values)));
        let _ = tx.send(result);
    });
    if let Err(e) = spawned {
        return Err(format!("{what}: could not start a thread: {e}"));
    }
    match rx.recv_timeout(limit) {
        Ok(Ok(Ok(()))) => Ok(Outcome::Ran),
        // A start-up error that names the parameter is a refusal too (a model path that does
        // not load, say): the node exits non-zero with it before it touches DDS.
        Ok(Ok(Err(e))) if e.contains(&format!("'{}'", case.key)) => Ok(Outcome::Refused(e)),
        Ok(Ok(Err(e))) => Err(format!("{what}: accepted, but the node then failed: {e}")),
        Ok(Err(panic)) => Err(format!("{what}: accepted, then panicked: {}", panic_message(panic.as_ref()))),
        Err(_) => Err(format!("{what}: accepted, then did not answer within {limit:?}")),
    }
}

/// Run every case of `T` and return the problems (empty: the node passed), with a count of
/// refused and accepted cases for the test's output.
pub fn fuzz<T, F>(base: &[(String, String)], limit: Duration, exercise: F) -> (Vec<String>, usize, usize)
where
    T: NodeParameters + Send + 'static,
    F: Fn(T) -> Result<(), String> + Send + Sync + Clone + 'static,
{
    let (mut problems, mut refused, mut ran) = (Vec::new(), 0, 0);
    let cases = match cases::<T>(base) {
        Ok(cases) => cases,
        Err(e) => return (vec![format!("the base parameters do not load: {e}")], 0, 0),
    };
    for case in cases {
        match run_case::<T, _>(&case, base, limit, exercise.clone()) {
            Ok(Outcome::Refused(_)) => refused += 1,
            Ok(Outcome::Ran) => ran += 1,
            Err(problem) => problems.push(problem),
        }
    }
    (problems, refused, ran)
}

const THREAD_PREFIX: &str = "fuzz ";

/// Panics on fuzz threads are expected and reported as problems; printing each with its
/// backtrace would bury the report (and symbolising takes seconds). Other threads' panics print
/// as before.
fn quiet_fuzz_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !std::thread::current().name().is_some_and(|n| n.starts_with(THREAD_PREFIX)) {
                previous(info);
            }
        }));
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::require;
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, Debug, Clone)]
    #[serde(default, deny_unknown_fields)]
    struct Toy {
        period_s: f64,
        cells: i64,
    }
    impl Default for Toy {
        fn default() -> Self {
            Toy { period_s: 1.0, cells: 4 }
        }
    }
    impl NodeParameters for Toy {
        fn validate(&self) -> Result<(), ParamError> {
            require(self.period_s > 0.0, "period_s", self.period_s, "must be positive")
        }
    }

    #[test]
    fn a_value_that_panics_or_hangs_the_core_is_reported_and_refusals_pass() {
        let exercise = |t: Toy| -> Result<(), String> {
            // Stands for a core with two bugs: a capacity it trusts, and a loop on a huge period.
            assert!(t.cells != 0, "zero cells");
            let _ = vec![0u8; usize::try_from(t.cells).map_err(|e| e.to_string())?.min(1 << 20)];
            if t.period_s > 1e100 {
                std::thread::sleep(Duration::from_secs(3));
            }
            Ok(())
        };
        let (problems, refused, ran) = fuzz::<Toy, _>(&[], Duration::from_secs(1), exercise);
        let joined = problems.join("\n");
        assert!(joined.contains("period_s:=1e300: accepted, then did not answer"), "{joined}");
        assert!(joined.contains("cells:=0: accepted, then panicked: zero cells"), "{joined}");
        assert!(joined.contains("cells:=-1: accepted, but the node then failed"), "{joined}");
        // .nan, -1, 0 and the wrong types are refused by name; the unknown key too.
        assert!(refused >= 8, "{refused} refused");
        assert_eq!(ran, 2, "period_s:=1e-300 and cells:=i64::MAX run");
    }
}
