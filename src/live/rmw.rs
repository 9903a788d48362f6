//! The names ROS 2's Zenoh middleware (rmw_zenoh) gives to topics and graph entities, and the
//! attachment it sends with every sample, so that startrack's topics are ROS 2 topics.
//!
//! Takes a domain id, a topic, a message type and the session's id; gives the data key expression
//! (`<domain>/<topic>/<dds type>/<type hash>`), the liveliness tokens that put a node and its
//! publishers and subscriptions in the ROS graph, and the 33-byte attachment (sequence number,
//! source stamp, publisher GID). The layout follows rmw_zenoh's `docs/design.md` (sections "Topic
//! and Service name mapping to Zenoh key expressions", "Graph Cache" and "Publishers").

use super::types::RosType;

/// A name that cannot be used in a key expression or a liveliness token.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    /// A topic that is not a valid ROS name.
    #[error(
        "topic `{topic}`: {why} (expected a ROS name such as /camera/depth/points: segments of letters, digits and `_`, separated by single `/`)"
    )]
    Topic { topic: String, why: &'static str },
    /// A node name or namespace that is not a valid ROS name.
    #[error("{what} `{name}`: {why} (expected letters, digits and `_`, not starting with a digit)")]
    Node {
        what: &'static str,
        name: String,
        why: &'static str,
    },
}

/// A checked, fully qualified ROS topic name (`/camera/depth/points`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic(String);

impl Topic {
    /// `name`, with a leading `/` added when it has none; an error when it is not a ROS name.
    pub fn new(name: &str) -> Result<Self, NameError> {
        let err = |why| NameError::Topic {
            topic: name.to_string(),
            why,
        };
        let body = name.strip_prefix('/').unwrap_or(name);
        if body.is_empty() {
            return Err(err("empty"));
        }
        for segment in body.split('/') {
            if segment.is_empty() {
                return Err(err("empty segment (`//` or a trailing `/`)"));
            }
            if !segment
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            {
                return Err(err("a character other than a letter, digit, `_` or `/`"));
            }
            if segment.starts_with(|c: char| c.is_ascii_digit()) {
                return Err(err("a segment starts with a digit"));
            }
        }
        Ok(Self(format!("/{body}")))
    }

    /// The name with its leading `/`.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The name without its leading `/`, as data key expressions spell it.
    pub fn relative(&self) -> &str {
        &self.0[1..]
    }
}

impl std::fmt::Display for Topic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The key expression of `topic`'s data in `domain`: `0/camera/depth/points/<dds type>/<hash>`.
pub fn data_key(domain: u32, topic: &Topic, ty: &RosType) -> String {
    format!(
        "{domain}/{}/{}/{}",
        topic.relative(),
        ty.dds_name(),
        ty.hash
    )
}

/// A name with each `/` replaced by `%` (`%` alone for an empty name), as liveliness tokens carry
/// namespaces, enclaves and topics.
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".to_string()
    } else {
        name.replace('/', "%")
    }
}

/// The QoS of an endpoint as its liveliness token states it: the default profile (reliable,
/// volatile, keep last) with a history depth. rmw_zenoh writes only the fields that differ from
/// the default, so this is `::,<depth>:,:,:,,`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// KEEP_LAST depth.
    pub depth: u32,
}

impl Default for Qos {
    /// The ROS default profile's depth, 10.
    fn default() -> Self {
        Self { depth: 10 }
    }
}

impl Qos {
    /// The compact form in liveliness tokens.
    pub fn to_keyexpr(&self) -> String {
        format!("::,{}:,:,:,,", self.depth)
    }
}

/// What an endpoint does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndpointKind {
    /// A message publisher (`MP`).
    Publisher,
    /// A message subscription (`MS`).
    Subscription,
}

impl EndpointKind {
    fn code(self) -> &'static str {
        match self {
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// A ROS node on one Zenoh session: what its liveliness tokens name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The Zenoh session id, as the session prints it (lowercase hex).
    pub session_id: String,
    /// The node's id within the session.
    pub node_id: u32,
    /// The node's name (`startrack`).
    pub name: String,
    /// The namespace (`""` or `/robot1`).
    pub namespace: String,
    /// The SROS enclave (`""` when not set).
    pub enclave: String,
}

impl Node {
    /// A node called `name` in `namespace` (`""` for none), checked.
    pub fn new(
        domain: u32,
        session_id: &str,
        name: &str,
        namespace: &str,
    ) -> Result<Self, NameError> {
        check_node_name("node name", name)?;
        if !namespace.is_empty() {
            let ns = namespace.strip_prefix('/').ok_or_else(|| NameError::Node {
                what: "namespace",
                name: namespace.to_string(),
                why: "does not start with `/`",
            })?;
            for segment in ns.split('/') {
                check_node_name("namespace", segment).map_err(|_| NameError::Node {
                    what: "namespace",
                    name: namespace.to_string(),
                    why: "a segment is empty or not a ROS name",
                })?;
            }
        }
        Ok(Self {
            domain,
            session_id: session_id.to_string(),
            node_id: 0,
            name: name.to_string(),
            namespace: namespace.to_string(),
            enclave: String::new(),
        })
    }

    fn prefix(&self, entity_id: u32, kind: &str) -> String {
        format!(
            "@ros2_lv/{}/{}/{}/{entity_id}/{kind}/{}/{}/{}",
            self.domain,
            self.session_id,
            self.node_id,
            mangle(&self.enclave),
            mangle(&self.namespace),
            self.name
        )
    }

    /// The node's own liveliness token (`NN`; its entity id is the node id).
    pub fn token(&self) -> String {
        self.prefix(self.node_id, "NN")
    }

    /// The liveliness token of the node's publisher or subscription `entity_id` on `topic`.
    pub fn endpoint_token(
        &self,
        kind: EndpointKind,
        entity_id: u32,
        topic: &Topic,
        ty: &RosType,
        qos: Qos,
    ) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.prefix(entity_id, kind.code()),
            mangle(topic.as_str()),
            ty.dds_name(),
            ty.hash,
            qos.to_keyexpr()
        )
    }

    /// The 16-byte GID of entity `entity_id`: a hash of the session id and the entity id, unique
    /// per session and entity as ROS requires (rmw_zenoh also derives it by hashing).
    pub fn gid(&self, entity_id: u32) -> [u8; 16] {
        let text = format!("{}/{}/{entity_id}", self.session_id, self.node_id);
        let mut out = [0u8; 16];
        out[..8].copy_from_slice(&fnv1a64(text.as_bytes(), 0xcbf2_9ce4_8422_2325).to_le_bytes());
        out[8..].copy_from_slice(&fnv1a64(text.as_bytes(), 0x6c62_272e_07bb_0142).to_le_bytes());
        out
    }
}

fn check_node_name(what: &'static str, name: &str) -> Result<(), NameError> {
    let err = |why| NameError::Node {
        what,
        name: name.to_string(),
        why,
    };
    if name.is_empty() {
        return Err(err("empty"));
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(err("a character other than a letter, digit or `_`"));
    }
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(err("starts with a digit"));
    }
    Ok(())
}

/// FNV-1a over `bytes` from `basis`.
fn fnv1a64(bytes: &[u8], basis: u64) -> u64 {
    bytes.iter().fold(basis, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The attachment on every sample: sequence number, source stamp and the publisher's GID.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number (from 1).
    pub sequence: i64,
    /// When the sample was published, ns since the UNIX epoch.
    pub source_stamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Bytes that are not an rmw_zenoh attachment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "attachment of {len} bytes: {why} (expected 33: int64 sequence, int64 stamp, 0x10, a 16-byte GID)"
)]
pub struct AttachmentError {
    pub len: usize,
    pub why: &'static str,
}

impl Attachment {
    /// The encoded size: 8 + 8 + 1 + 16.
    pub const LEN: usize = 33;

    /// The 33 bytes: int64 LE sequence, int64 LE stamp, the GID's length (16), the GID.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let mut out = [0u8; Self::LEN];
        out[..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_stamp_ns.to_le_bytes());
        out[16] = 16;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// Reads the 33 bytes [`encode`](Self::encode) writes.
    pub fn decode(bytes: &[u8]) -> Result<Self, AttachmentError> {
        let err = |why| AttachmentError {
            len: bytes.len(),
            why,
        };
        if bytes.len() != Self::LEN {
            return Err(err("wrong length"));
        }
        if bytes[16] != 16 {
            return Err(err("the GID length byte is not 16"));
        }
        let i64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(b)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Self {
            sequence: i64_at(0),
            source_stamp_ns: i64_at(8),
            gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::types;

    #[test]
    fn bad_topics_are_errors_naming_the_topic() {
        for bad in ["", "/", "//a", "/a/", "/a b", "/1a", "/a//b", "/a/ü"] {
            let e = Topic::new(bad).unwrap_err();
            assert!(e.to_string().contains(&format!("`{bad}`")), "{e}");
        }
        assert_eq!(Topic::new("chatter").unwrap().as_str(), "/chatter");
        assert_eq!(Topic::new("/a/b_2").unwrap().relative(), "a/b_2");
    }

    #[test]
    fn data_keys_match_the_design_document() {
        let chatter = Topic::new("/chatter").unwrap();
        assert_eq!(
            data_key(0, &chatter, &types::STRING),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let namespaced = Topic::new("/robot1/chatter").unwrap();
        assert_eq!(
            data_key(0, &namespaced, &types::STRING),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let points = Topic::new("/camera/depth/points").unwrap();
        assert_eq!(
            data_key(0, &points, &types::POINTCLOUD2),
            "0/camera/depth/points/sensor_msgs::msg::dds_::PointCloud2_/RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5"
        );
    }

    #[test]
    fn liveliness_tokens_match_the_design_document() {
        let listener = Node::new(2, "aac3178e146ba6f1fc6e6a4085e77f21", "listener", "").unwrap();
        assert_eq!(
            listener.token(),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
        );
        let chatter = Topic::new("/chatter").unwrap();
        assert_eq!(
            listener.endpoint_token(
                EndpointKind::Subscription,
                10,
                &chatter,
                &types::STRING,
                Qos::default()
            ),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
        let talker = Node::new(2, "8b20917502ee955ac4476e0266340d5c", "talker", "").unwrap();
        assert_eq!(
            talker.endpoint_token(
                EndpointKind::Publisher,
                10,
                &chatter,
                &types::STRING,
                Qos { depth: 7 }
            ),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
        );
    }

    #[test]
    fn namespaces_are_mangled_and_checked() {
        let n = Node::new(0, "1", "startrack", "/factory/cell_2").unwrap();
        assert_eq!(n.token(), "@ros2_lv/0/1/0/0/NN/%/%factory%cell_2/startrack");
        assert!(Node::new(0, "1", "", "").is_err());
        assert!(Node::new(0, "1", "start-track", "").is_err());
        assert!(Node::new(0, "1", "a", "factory").is_err());
        assert!(Node::new(0, "1", "a", "/f//g").is_err());
    }

    #[test]
    fn gids_differ_per_entity_and_session() {
        let a = Node::new(0, "aa", "n", "").unwrap();
        let b = Node::new(0, "ab", "n", "").unwrap();
        assert_ne!(a.gid(1), a.gid(2));
        assert_ne!(a.gid(1), b.gid(1));
        assert_eq!(a.gid(1), a.gid(1));
    }

    #[test]
    fn attachment_layout() {
        let a = Attachment {
            sequence: 258,
            source_stamp_ns: -2,
            gid: core::array::from_fn(|i| i as u8 + 1),
        };
        let bytes = a.encode();
        assert_eq!(&bytes[..8], &[2, 1, 0, 0, 0, 0, 0, 0]);
        assert_eq!(
            &bytes[8..16],
            &[0xfe, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff]
        );
        assert_eq!(bytes[16], 0x10);
        assert_eq!(bytes[17], 1);
        assert_eq!(bytes[32], 16);
        assert_eq!(Attachment::decode(&bytes).unwrap(), a);
        assert!(Attachment::decode(&bytes[..32]).is_err());
        assert!(Attachment::decode(&[]).is_err());
        let mut bad = bytes;
        bad[16] = 8;
        let e = Attachment::decode(&bad).unwrap_err();
        assert!(e.to_string().contains("GID length"), "{e}");
    }
}
