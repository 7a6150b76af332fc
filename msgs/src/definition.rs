//! Assembly of the rosbag2 `ros2msg` schema text from `.msg` definitions.
//!
//! rosbag2 writes a type's own text, then for every dependency not yet written (depth first,
//! dependencies of one type in sorted order) a line of 80 `=`, a line `MSG: pkg/Name` and that
//! dependency's text. Dependencies are read from the field types of the text itself, so the
//! table in `registry.rs` is the single source of truth.

use std::collections::BTreeSet;

use crate::registry::known_definition;

const SEPARATOR: &str = "================================================================================";

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring",
];

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DefinitionError {
    #[error("message type {0} is not known to navid_msgs")]
    UnknownType(String),
}

/// Field types of a `.msg` text that are other messages, as `pkg/Name`, sorted and unique.
///
/// `package` resolves relative names (`Pose` inside geometry_msgs is `geometry_msgs/Pose`).
pub fn dependencies(package: &str, text: &str) -> BTreeSet<String> {
    let mut deps = BTreeSet::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(type_token) = line.split_whitespace().next() else {
            continue;
        };
        // Strip array and bounded-string suffixes: `Point[]`, `float64[36]`, `string<=10`.
        let base = type_token.split(['[', '<']).next().unwrap_or(type_token);
        if PRIMITIVES.contains(&base) {
            continue;
        }
        let full = match base.split_once('/') {
            Some((pkg, name)) => format!("{pkg}/{}", name.trim_start_matches("msg/")),
            None if base == "Header" => "std_msgs/Header".to_string(),
            None => format!("{package}/{base}"),
        };
        deps.insert(full);
    }
    deps
}

/// The full rosbag2 schema text of `type_name` (`pkg/Name` or `pkg/msg/Name`).
pub fn full_definition(type_name: &str) -> Result<String, DefinitionError> {
    let short = type_name.replacen("/msg/", "/", 1);
    let text = known_definition(&short).ok_or_else(|| DefinitionError::UnknownType(short.clone()))?;
    let mut seen = BTreeSet::new();
    let mut out = text.trim_end().to_string();
    append_dependencies(&short, text, &mut seen, &mut out)?;
    out.push('\n');
    Ok(out)
}

fn append_dependencies(
    type_name: &str,
    text: &str,
    seen: &mut BTreeSet<String>,
    out: &mut String,
) -> Result<(), DefinitionError> {
    let package = type_name.split('/').next().unwrap_or("");
    for dep in dependencies(package, text) {
        if !seen.insert(dep.clone()) {
            continue;
        }
        let dep_text = known_definition(&dep).ok_or_else(|| DefinitionError::UnknownType(dep.clone()))?;
        out.push('\n');
        out.push_str(SEPARATOR);
        out.push_str("\nMSG: ");
        out.push_str(&dep);
        out.push('\n');
        out.push_str(dep_text.trim_end());
        append_dependencies(&dep, dep_text, seen, out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KNOWN_TYPES;

    #[test]
    fn table_is_sorted_for_binary_search() {
        let names: Vec<_> = KNOWN_TYPES.iter().map(|(n, _)| *n).collect();
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(names, sorted);
    }

    #[test]
    fn every_dependency_of_every_type_is_known() {
        for (name, _) in KNOWN_TYPES {
            full_definition(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn image_definition_has_header_and_time_once_each() {
        let text = full_definition("sensor_msgs/msg/Image").unwrap();
        assert!(text.starts_with("std_msgs/Header header\n"));
        assert_eq!(text.matches("MSG: std_msgs/Header\n").count(), 1);
        assert_eq!(text.matches("MSG: builtin_interfaces/Time\n").count(), 1);
        assert_eq!(text.matches(&format!("{SEPARATOR}\nMSG: ")).count(), 2);
    }

    #[test]
    fn dependencies_resolve_relative_and_array_types() {
        let deps =
            dependencies("visualization_msgs", "UVCoordinate[] uv\ngeometry_msgs/Point[] p\nint32 X=1\nfloat64[36] c");
        let deps: Vec<_> = deps.into_iter().collect();
        assert_eq!(deps, vec!["geometry_msgs/Point", "visualization_msgs/UVCoordinate"]);
    }

    #[test]
    fn unknown_type_is_an_error() {
        assert_eq!(full_definition("foo_msgs/msg/Bar"), Err(DefinitionError::UnknownType("foo_msgs/Bar".into())));
    }
}
