//! The Zenoh side of `serve` and `replay` (cargo feature `zenoh`): a session configured as
//! rmw_zenoh configures its own (peer mode, multicast scouting off, gossip on), a ROS node with its
//! liveliness tokens, and publishers and subscriptions on rmw_zenoh's data keys with the 33-byte
//! attachment on every sample.
//!
//! Takes endpoints (`tcp/127.0.0.1:7447`) or a Zenoh configuration file; gives [`RosNode`],
//! [`RosPublisher`] and the [`Received`] samples of a subscription.

use std::borrow::Cow;
use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;

use super::rmw::{Attachment, EndpointKind, NameError, Node, Qos, Topic, data_key};
use super::types::RosType;

/// A Zenoh failure, naming what was being done.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// Zenoh refused an operation.
    #[error("{what}: {source}")]
    Zenoh {
        what: String,
        #[source]
        source: zenoh::Error,
    },
    /// A Zenoh configuration file could not be read.
    #[error("reading the Zenoh configuration {}: {source}", path.display())]
    Config {
        path: PathBuf,
        #[source]
        source: zenoh::Error,
    },
    /// A topic or node name that ROS would refuse.
    #[error(transparent)]
    Name(#[from] NameError),
}

fn zenoh_err(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> TransportError {
    let what = what.into();
    move |source| TransportError::Zenoh { what, source }
}

/// Where a session connects and listens.
#[derive(Debug, Clone, Default)]
pub struct SessionOptions {
    /// A Zenoh configuration file (JSON5); the endpoints below are added to it.
    pub config_file: Option<PathBuf>,
    /// Endpoints to connect to (a router, `tcp/localhost:7447`, or another peer).
    pub connect: Vec<String>,
    /// Endpoints to listen on (`tcp/127.0.0.1:7448`).
    pub listen: Vec<String>,
    /// UDP multicast scouting: off as in rmw_zenoh (the router does discovery).
    pub multicast_scouting: bool,
}

/// Opens a session in peer mode: `options`' endpoints (listening on loopback, `tcp/localhost:0`,
/// when none is given), multicast scouting as asked, gossip scouting
/// on. A peer whose endpoint is not there yet keeps retrying, and one whose link closes (a router
/// restarting) reconnects: Zenoh's defaults for peers.
pub fn open_session(options: &SessionOptions) -> Result<zenoh::Session, TransportError> {
    let mut config = match &options.config_file {
        Some(path) => zenoh::Config::from_file(path).map_err(|source| TransportError::Config {
            path: path.clone(),
            source,
        })?,
        None => zenoh::Config::default(),
    };
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(zenoh_err(format!("setting Zenoh `{key}` to {value}")))
    };
    if options.config_file.is_none() {
        set("mode", "\"peer\"".into())?;
        set("scouting/gossip/enabled", "true".into())?;
    }
    set(
        "scouting/multicast/enabled",
        options.multicast_scouting.to_string(),
    )?;
    if !options.connect.is_empty() {
        set("connect/endpoints", json_list(&options.connect))?;
    }
    if !options.listen.is_empty() {
        set("listen/endpoints", json_list(&options.listen))?;
    } else if options.config_file.is_none() {
        // rmw_zenoh's sessions listen on loopback only, for the peers on this host.
        set(
            "listen/endpoints",
            json_list(&["tcp/localhost:0".to_string()]),
        )?;
    }
    zenoh::open(config).wait().map_err(zenoh_err(format!(
        "opening a Zenoh session (connect {:?}, listen {:?})",
        options.connect, options.listen
    )))
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).expect("a list of strings is JSON")
}

/// Nanoseconds since the UNIX epoch now (the attachment's source stamp).
pub fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

/// A ROS node on a Zenoh session: its liveliness token is declared while it lives.
pub struct RosNode {
    session: zenoh::Session,
    node: Node,
    next_entity: u32,
    _token: LivelinessToken,
}

impl RosNode {
    /// Declares node `name` in `namespace` (`""` for none) of ROS domain `domain`.
    pub fn new(
        session: zenoh::Session,
        domain: u32,
        name: &str,
        namespace: &str,
    ) -> Result<Self, TransportError> {
        let node = Node::new(domain, &session.zid().to_string(), name, namespace)?;
        let token = session
            .liveliness()
            .declare_token(node.token())
            .wait()
            .map_err(zenoh_err(format!("declaring node token {}", node.token())))?;
        Ok(Self {
            session,
            node,
            // The node is entity 0 (rmw_zenoh numbers a context's entities in one sequence).
            next_entity: 1,
            _token: token,
        })
    }

    /// The node's names.
    pub fn node(&self) -> &Node {
        &self.node
    }

    fn declare_endpoint(
        &mut self,
        kind: EndpointKind,
        topic: &Topic,
        ty: &RosType,
    ) -> Result<(u32, LivelinessToken), TransportError> {
        let entity = self.next_entity;
        self.next_entity += 1;
        let key = self
            .node
            .endpoint_token(kind, entity, topic, ty, Qos::default());
        let token = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(zenoh_err(format!("declaring liveliness token {key}")))?;
        Ok((entity, token))
    }

    /// A publisher of `ty` on `topic`; `block` makes a congested put wait (lossless) instead of
    /// dropping the sample.
    pub fn publisher(
        &mut self,
        topic: &Topic,
        ty: &RosType,
        block: bool,
    ) -> Result<RosPublisher, TransportError> {
        let key = data_key(self.node.domain, topic, ty);
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .congestion_control(if block {
                CongestionControl::Block
            } else {
                CongestionControl::Drop
            })
            .wait()
            .map_err(zenoh_err(format!("declaring publisher {key}")))?;
        let (entity, token) = self.declare_endpoint(EndpointKind::Publisher, topic, ty)?;
        Ok(RosPublisher {
            publisher,
            gid: self.node.gid(entity),
            sequence: 0,
            key,
            _token: token,
        })
    }

    /// A subscription to `ty` on `topic`: `callback` runs on Zenoh's receiving thread for each
    /// sample (a callback that blocks holds the sender back).
    pub fn subscribe(
        &mut self,
        topic: &Topic,
        ty: &RosType,
        callback: impl Fn(Received) + Send + Sync + 'static,
    ) -> Result<RosSubscription, TransportError> {
        let key = data_key(self.node.domain, topic, ty);
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let attachment = sample
                    .attachment()
                    .and_then(|a| Attachment::decode(&a.to_bytes()).ok());
                callback(Received {
                    // A reference to Zenoh's buffers, not a copy.
                    payload: sample.payload().clone(),
                    attachment,
                    received_ns: now_ns(),
                });
            })
            .wait()
            .map_err(zenoh_err(format!("declaring subscriber {key}")))?;
        let (_, token) = self.declare_endpoint(EndpointKind::Subscription, topic, ty)?;
        Ok(RosSubscription {
            _subscriber: subscriber,
            _token: token,
        })
    }

    /// Closes the session (its tokens and declarations go with it).
    pub fn close(self) -> Result<(), TransportError> {
        self.session
            .close()
            .wait()
            .map_err(zenoh_err("closing the Zenoh session"))
    }
}

/// A subscription; dropping it undeclares it.
pub struct RosSubscription {
    _subscriber: Subscriber<()>,
    _token: LivelinessToken,
}

/// One received sample.
#[derive(Debug, Clone)]
pub struct Received {
    /// The CDR message, in Zenoh's buffers: one piece, or the fragments a large message came in.
    pub payload: ZBytes,
    /// The rmw_zenoh attachment, when the sample has a well-formed one.
    pub attachment: Option<Attachment>,
    /// When it arrived, ns since the epoch.
    pub received_ns: i64,
}

impl Received {
    /// The message's bytes: borrowed when Zenoh holds them in one piece, else gathered into a
    /// new buffer ([`contiguous`] gathers into a reused one).
    pub fn bytes(&self) -> Cow<'_, [u8]> {
        self.payload.to_bytes()
    }
}

/// The bytes of `payload` as one slice: its own when Zenoh holds it in one piece, else its
/// fragments copied into `buffer`, whose allocation is kept from message to message (a large
/// message arrives in fragments of the link's batch size, 64 kB).
pub fn contiguous<'a>(payload: &'a ZBytes, buffer: &'a mut Vec<u8>) -> &'a [u8] {
    let mut slices = payload.slices();
    match (slices.next(), slices.next()) {
        (None, _) => &[],
        (Some(one), None) => one,
        _ => {
            buffer.clear();
            buffer.reserve(payload.len());
            for s in payload.slices() {
                buffer.extend_from_slice(s);
            }
            buffer
        }
    }
}

/// The header stamp (ns) of a message whose header is in its first piece, without gathering
/// the rest; `None` when it cannot be read.
pub fn header_stamp_ns(payload: &ZBytes) -> Option<i64> {
    let first = payload.slices().next()?;
    super::pairing::header_stamp_ns(first)
        .ok()
        .or_else(|| super::pairing::header_stamp_ns(&payload.to_bytes()).ok())
}

/// A publisher: each put carries the next sequence number, the source stamp and the GID.
pub struct RosPublisher {
    publisher: Publisher<'static>,
    gid: [u8; 16],
    sequence: i64,
    key: String,
    _token: LivelinessToken,
}

impl RosPublisher {
    /// Publishes one CDR message.
    pub fn put(&mut self, payload: &[u8]) -> Result<(), TransportError> {
        self.sequence += 1;
        let attachment = Attachment {
            sequence: self.sequence,
            source_stamp_ns: now_ns(),
            gid: self.gid,
        };
        self.publisher
            .put(payload.to_vec())
            .attachment(attachment.encode().to_vec())
            .wait()
            .map_err(zenoh_err(format!("publishing on {}", self.key)))
    }

    /// Whether a subscriber on the key is known to this session now.
    pub fn has_subscribers(&self) -> Result<bool, TransportError> {
        Ok(self
            .publisher
            .matching_status()
            .wait()
            .map_err(zenoh_err(format!("asking for subscribers of {}", self.key)))?
            .matching())
    }

    /// The data key expression.
    pub fn key(&self) -> &str {
        &self.key
    }
}
