//! ROS 2 name resolution: node namespace, `~` (private names) and remap rules, so every topic
//! navid creates has an absolute name (ros2-client would otherwise map a relative name in the
//! root namespace to `rt//name`).

use crate::args::Remap;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum NameError {
    #[error("invalid ROS name '{name}': {reason}")]
    Invalid { name: String, reason: &'static str },
}

/// Check a name against the ROS 2 rules navid relies on (tokens of `[A-Za-z0-9_]`, separated by
/// single `/`, not starting with a digit, optional leading `/` or `~/`).
pub fn validate(name: &str) -> Result<(), NameError> {
    let invalid = |reason| Err(NameError::Invalid { name: name.to_string(), reason });
    let body = name.strip_prefix("~/").or_else(|| name.strip_prefix('/')).unwrap_or(name);
    if name.is_empty() {
        return invalid("empty");
    }
    if name == "/" || name == "~" {
        return Ok(());
    }
    if body.ends_with('/') {
        return invalid("ends with '/'");
    }
    for token in body.split('/') {
        if token.is_empty() {
            return invalid("contains '//'");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return invalid("a token starts with a digit");
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return invalid("only letters, digits, '_' and '/' are allowed");
        }
    }
    Ok(())
}

/// A namespace in canonical form: leading `/`, no trailing `/` (root is `/`).
pub fn normalize_namespace(ns: &str) -> Result<String, NameError> {
    let trimmed = ns.trim_end_matches('/');
    let ns = if trimmed.starts_with('/') { trimmed.to_string() } else { format!("/{trimmed}") };
    validate(&ns)?;
    Ok(ns)
}

/// Expand `name` to an absolute name for a node `node_name` in `namespace` (canonical form).
pub fn expand(name: &str, namespace: &str, node_name: &str) -> Result<String, NameError> {
    validate(name)?;
    let join = |base: &str, rest: &str| if base == "/" { format!("/{rest}") } else { format!("{base}/{rest}") };
    Ok(if name.starts_with('/') {
        name.to_string()
    } else if name == "~" {
        join(namespace, node_name)
    } else if let Some(rest) = name.strip_prefix("~/") {
        join(&join(namespace, node_name), rest)
    } else {
        join(namespace, name)
    })
}

/// Resolve a topic name: expand it, then apply the first remap rule whose expanded `from`
/// equals it (rules restricted to another node are skipped); the target is expanded too.
pub fn resolve_topic(name: &str, namespace: &str, node_name: &str, remaps: &[Remap]) -> Result<String, NameError> {
    let expanded = expand(name, namespace, node_name)?;
    for rule in remaps {
        if rule.node.as_deref().is_some_and(|n| n != node_name) {
            continue;
        }
        if expand(&rule.from, namespace, node_name)? == expanded {
            return expand(&rule.to, namespace, node_name);
        }
    }
    Ok(expanded)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn remap(from: &str, to: &str) -> Remap {
        Remap { node: None, from: from.into(), to: to.into() }
    }

    #[test]
    fn expands_relative_private_and_absolute_names() {
        assert_eq!(expand("chatter", "/", "n").unwrap(), "/chatter");
        assert_eq!(expand("chatter", "/robot", "n").unwrap(), "/robot/chatter");
        assert_eq!(expand("~/diag", "/robot", "n").unwrap(), "/robot/n/diag");
        assert_eq!(expand("~/diag", "/", "n").unwrap(), "/n/diag");
        assert_eq!(expand("/abs/t", "/robot", "n").unwrap(), "/abs/t");
    }

    #[test]
    fn remaps_apply_to_expanded_names_first_rule_wins() {
        let rules = [remap("image", "/cam/a"), remap("/robot/image", "/cam/b")];
        assert_eq!(resolve_topic("image", "/robot", "n", &rules).unwrap(), "/cam/a");
        assert_eq!(resolve_topic("/robot/image", "/robot", "n", &rules).unwrap(), "/cam/a");
        assert_eq!(resolve_topic("other", "/robot", "n", &rules).unwrap(), "/robot/other");
        // Relative targets are resolved in the node's namespace.
        assert_eq!(resolve_topic("/x", "/ns", "n", &[remap("/x", "y")]).unwrap(), "/ns/y");
    }

    #[test]
    fn node_specific_rules_only_match_that_node() {
        let rules = [Remap { node: Some("other".into()), from: "t".into(), to: "u".into() }];
        assert_eq!(resolve_topic("t", "/", "me", &rules).unwrap(), "/t");
        assert_eq!(resolve_topic("t", "/", "other", &rules).unwrap(), "/u");
    }

    #[test]
    fn rejects_malformed_names() {
        for bad in ["", "a//b", "1abc", "a b", "a/", "ca$h"] {
            assert!(validate(bad).is_err(), "{bad:?}");
        }
        assert_eq!(normalize_namespace("robot/").unwrap(), "/robot");
        assert_eq!(normalize_namespace("/").unwrap(), "/");
    }
}
