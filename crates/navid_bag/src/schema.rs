//! A syntax check of `ros2msg` schema texts, so that a schema that does not parse is reported
//! (with its line) instead of surfacing later as a decoding failure.

/// Check a `ros2msg` text: sections separated by a line of `=`s and a `MSG: pkg/Name` line; in
/// each, every line is a comment, blank, `---` (service/action parts), `type name [default]`
/// or `type NAME=value`.
pub fn check_ros2msg(text: &str) -> Result<(), String> {
    let mut expect_msg_header = false;
    for (number, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        let at = |what: &str| format!("line {}: {what}: '{}'", number + 1, raw.trim());
        // `---` separates the parts of service and action definitions.
        if line.is_empty() || line == "---" {
            continue;
        }
        if line.len() >= 3 && line.chars().all(|c| c == '=') {
            expect_msg_header = true;
            continue;
        }
        if expect_msg_header {
            match line.strip_prefix("MSG:") {
                Some(name) if valid_type(name.trim()) => {
                    expect_msg_header = false;
                    continue;
                }
                _ => return Err(at("expected 'MSG: pkg/Name' after a separator")),
            }
        }
        let mut parts = line.splitn(2, char::is_whitespace);
        let type_token = parts.next().unwrap_or("");
        let rest = parts.next().unwrap_or("").trim();
        if !valid_type(type_token) {
            return Err(at("not a field type"));
        }
        let name = rest.split(|c: char| c.is_whitespace() || c == '=').next().unwrap_or("");
        if name.is_empty()
            || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            || name.starts_with(|c: char| c.is_ascii_digit())
        {
            return Err(at("expected a field name after the type"));
        }
    }
    if expect_msg_header {
        return Err("text ends after a separator, without its 'MSG:' line".into());
    }
    Ok(())
}

/// `float64`, `string<=10`, `Point[]`, `uint8[36]`, `geometry_msgs/Pose[<=5]`, `pkg/msg/Name`.
fn valid_type(token: &str) -> bool {
    let base = token.split('[').next().unwrap_or("");
    let base = base.split("<=").next().unwrap_or("");
    let array_ok = match token.find('[') {
        Some(i) => {
            token.ends_with(']')
                && token[i + 1..token.len() - 1].trim_start_matches("<=").chars().all(|c| c.is_ascii_digit())
        }
        None => true,
    };
    !base.is_empty()
        && array_ok
        && base.split('/').all(|part| !part.is_empty() && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_every_navid_definition_and_rosbag2_forms() {
        for (name, _) in navid_msgs::KNOWN_TYPES {
            let text = navid_msgs::definition::full_definition(name).unwrap();
            check_ros2msg(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        check_ros2msg("string<=10 s\nint32[<=5] a\nfloat64 x 1.5 # c\nint8 K=-3\n---\nbool ok\n").unwrap();
    }

    #[test]
    fn rejects_broken_texts_with_the_line() {
        assert_eq!(check_ros2msg("int32 a\n!!! nonsense\n").unwrap_err(), "line 2: not a field type: '!!! nonsense'");
        assert!(check_ros2msg("int32\n").unwrap_err().contains("field name"));
        assert!(check_ros2msg("int32 a\n=====\nint32 b\n").unwrap_err().contains("MSG:"));
        assert!(check_ros2msg("uint8[x] data\n").is_err());
    }
}
