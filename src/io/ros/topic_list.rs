//! Errors about a bag's topics that a person can read: a summary line, then a few candidates.
//!
//! Takes what was looked for and the bag's topic list; gives an error text whose first line says
//! what was looked for and how many topics the bag has, followed by at most [`MAX_CANDIDATES`]
//! topics, one per line with its type, the ones `--topic` could read first, and a last line
//! counting the rest. No line grows with the bag (a librealsense bag has ~70 topics, a robot's bag
//! hundreds): every name is cut at [`MAX_NAME_CHARS`]. `startrack info` lists every topic.

use super::bag::TopicInfo;

/// Candidate topics listed under the summary line.
pub const MAX_CANDIDATES: usize = 10;

/// Longest topic name or type shown (longer ones are cut with `…`).
pub const MAX_NAME_CHARS: usize = 120;

fn cut(s: &str) -> String {
    match s.char_indices().nth(MAX_NAME_CHARS) {
        Some((at, _)) => format!("{}…", &s[..at]),
        None => s.to_string(),
    }
}

/// How likely a topic is what the user meant: images and clouds first, then other sensor data.
fn rank(t: &TopicInfo) -> u8 {
    let ty = t.short_type();
    match ty.as_str() {
        "sensor_msgs/PointCloud2" | "sensor_msgs/Image" => 0,
        "sensor_msgs/CameraInfo" | "sensor_msgs/PointCloud" | "sensor_msgs/LaserScan" => 1,
        _ if ty.starts_with("sensor_msgs/") => 2,
        _ => 3,
    }
}

/// `summary` (which must not end in punctuation), the topic count, and the candidate lines.
pub fn summary(what: &str, topics: &[TopicInfo]) -> String {
    let mut order: Vec<usize> = (0..topics.len()).collect();
    order.sort_by_key(|&i| (rank(&topics[i]), i));
    let shown = order.len().min(MAX_CANDIDATES);
    let noun = if topics.len() == 1 { "topic" } else { "topics" };
    let mut text = format!("{what}; the bag has {} {noun}", topics.len());
    if shown > 0 {
        text.push(':');
    }
    for &i in &order[..shown] {
        let t = &topics[i];
        text.push_str(&format!("\n  {} ({})", cut(&t.name), cut(&t.type_name)));
    }
    if order.len() > shown {
        text.push_str(&format!(
            "\n  ... and {} more (`startrack info` lists them all)",
            order.len() - shown
        ));
    }
    text
}

/// Several suitable topics: on the summary line when they fit, else the first [`MAX_CANDIDATES`]
/// one per line.
pub fn several(names: &[&str]) -> String {
    let joined = names.join(", ");
    if names.len() <= MAX_CANDIDATES && joined.chars().count() <= 2 * MAX_NAME_CHARS {
        return format!("several suitable topics, choose one with --topic: {joined}");
    }
    let mut text = format!(
        "several suitable topics ({}), choose one with --topic:",
        names.len()
    );
    for n in names.iter().take(MAX_CANDIDATES) {
        text.push_str(&format!("\n  {}", cut(n)));
    }
    if names.len() > MAX_CANDIDATES {
        text.push_str(&format!(
            "\n  ... and {} more",
            names.len() - MAX_CANDIDATES
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topic(name: &str, ty: &str) -> TopicInfo {
        TopicInfo {
            name: name.into(),
            type_name: ty.into(),
            encoding: None,
            message_count: None,
        }
    }

    #[test]
    fn no_topics_and_one_topic() {
        assert_eq!(summary("none here", &[]), "none here; the bag has 0 topics");
        assert_eq!(
            summary("none here", &[topic("/a", "std_msgs/String")]),
            "none here; the bag has 1 topic:\n  /a (std_msgs/String)"
        );
    }

    #[test]
    fn many_long_topics_stay_within_twelve_short_lines_images_first() {
        let long = "x".repeat(5000);
        let mut topics: Vec<TopicInfo> = (0..500)
            .map(|i| topic(&format!("/t{i}/{long}"), "std_msgs/String"))
            .collect();
        topics.push(topic("/cam/image", "sensor_msgs/msg/Image"));
        let text = summary("no cloud", &topics);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 12, "{text}");
        assert!(lines.iter().all(|l| l.chars().count() <= 300), "{text}");
        assert_eq!(lines[0], "no cloud; the bag has 501 topics:");
        assert_eq!(lines[1], "  /cam/image (sensor_msgs/msg/Image)");
        assert_eq!(
            lines[11],
            "  ... and 491 more (`startrack info` lists them all)"
        );
        let names: Vec<String> = (0..30).map(|i| format!("/c{i}")).collect();
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let text = several(&refs);
        assert_eq!(text.lines().count(), 12);
        assert!(text.starts_with("several suitable topics (30)"));
        assert_eq!(
            several(&["/a", "/b"]),
            "several suitable topics, choose one with --topic: /a, /b"
        );
    }
}
