//! The message types startrack speaks live, with their REP-2011 type hashes, and the type
//! descriptions those hashes are computed from.
//!
//! A type hash (`RIHS01_<sha256 hex>`) is the SHA-256 of the type's description as canonical JSON:
//! the type's fields (name, field type id, array capacity, string capacity, nested type name, no
//! default values or constants) followed by every type it refers to, sorted by name, written with
//! `", "` and `": "` separators (REP-2011, "Type description hashing"; rosidl's
//! `rosidl_generator_type_description`). The hashes below are literals; the tests recompute them
//! from [`description_json`], so a wrong field table cannot hide behind a right-looking string.

/// A ROS 2 message type as it appears on the wire: its name and its type hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `sensor_msgs/msg/PointCloud2`.
    pub name: &'static str,
    /// `RIHS01_` and the SHA-256 of the type description, in lowercase hex.
    pub hash: &'static str,
}

impl RosType {
    /// The DDS name, `sensor_msgs::msg::dds_::PointCloud2_`, as key expressions spell the type.
    pub fn dds_name(&self) -> String {
        match self.name.rsplit_once('/') {
            Some((package_kind, short)) => {
                format!("{}::dds_::{short}_", package_kind.replace('/', "::"))
            }
            None => format!("{}_", self.name),
        }
    }
}

/// `sensor_msgs/msg/PointCloud2`.
pub const POINTCLOUD2: RosType = RosType {
    name: "sensor_msgs/msg/PointCloud2",
    hash: "RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5",
};

/// `nav_msgs/msg/Odometry`.
pub const ODOMETRY: RosType = RosType {
    name: "nav_msgs/msg/Odometry",
    hash: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
};

/// `geometry_msgs/msg/PolygonStamped`.
pub const POLYGON_STAMPED: RosType = RosType {
    name: "geometry_msgs/msg/PolygonStamped",
    hash: "RIHS01_b7cf07932f1523d4b4088075945c1a0141f7cd21da87cc940fc61652e9138b46",
};

/// `sensor_msgs/msg/Image` (a depth image, for `serve --camera-info`).
pub const IMAGE: RosType = RosType {
    name: "sensor_msgs/msg/Image",
    hash: "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
};

/// `sensor_msgs/msg/CameraInfo` (the intrinsics of a depth image).
pub const CAMERA_INFO: RosType = RosType {
    name: "sensor_msgs/msg/CameraInfo",
    hash: "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275",
};

/// `std_msgs/msg/String`.
pub const STRING: RosType = RosType {
    name: "std_msgs/msg/String",
    hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
};

/// Field type ids of `type_description_interfaces/msg/FieldType` used below.
mod field_type {
    pub const NESTED: u8 = 1;
    pub const UINT8: u8 = 3;
    pub const INT32: u8 = 6;
    pub const UINT32: u8 = 7;
    pub const FLOAT: u8 = 10;
    pub const DOUBLE: u8 = 11;
    pub const BOOLEAN: u8 = 15;
    pub const STRING: u8 = 17;
    /// Added to an element type for a fixed-size array.
    pub const ARRAY: u8 = 48;
    /// Added to an element type for an unbounded sequence.
    pub const SEQUENCE: u8 = 144;
}

/// One field of a type description.
#[derive(Debug, Clone, Copy)]
struct Field {
    name: &'static str,
    type_id: u8,
    capacity: u32,
    nested: &'static str,
}

const fn plain(name: &'static str, type_id: u8) -> Field {
    Field {
        name,
        type_id,
        capacity: 0,
        nested: "",
    }
}

const fn nested(name: &'static str, type_name: &'static str) -> Field {
    Field {
        name,
        type_id: field_type::NESTED,
        capacity: 0,
        nested: type_name,
    }
}

const fn sequence_of(name: &'static str, type_name: &'static str) -> Field {
    Field {
        name,
        type_id: field_type::NESTED + field_type::SEQUENCE,
        capacity: 0,
        nested: type_name,
    }
}

const fn array_of(name: &'static str, type_id: u8, capacity: u32) -> Field {
    Field {
        name,
        type_id: type_id + field_type::ARRAY,
        capacity,
        nested: "",
    }
}

const COVARIANCE: Field = array_of("covariance", field_type::DOUBLE, 36);

use field_type::{BOOLEAN, DOUBLE, FLOAT, INT32, STRING as STR, UINT8, UINT32};

/// Every type the six messages are built from, with its fields in declaration order.
const DESCRIPTIONS: &[(&str, &[Field])] = &[
    (
        "builtin_interfaces/msg/Time",
        &[plain("sec", INT32), plain("nanosec", UINT32)],
    ),
    (
        "std_msgs/msg/Header",
        &[
            nested("stamp", "builtin_interfaces/msg/Time"),
            plain("frame_id", STR),
        ],
    ),
    ("std_msgs/msg/String", &[plain("data", STR)]),
    (
        "geometry_msgs/msg/Point",
        &[plain("x", DOUBLE), plain("y", DOUBLE), plain("z", DOUBLE)],
    ),
    (
        "geometry_msgs/msg/Vector3",
        &[plain("x", DOUBLE), plain("y", DOUBLE), plain("z", DOUBLE)],
    ),
    (
        "geometry_msgs/msg/Quaternion",
        &[
            plain("x", DOUBLE),
            plain("y", DOUBLE),
            plain("z", DOUBLE),
            plain("w", DOUBLE),
        ],
    ),
    (
        "geometry_msgs/msg/Pose",
        &[
            nested("position", "geometry_msgs/msg/Point"),
            nested("orientation", "geometry_msgs/msg/Quaternion"),
        ],
    ),
    (
        "geometry_msgs/msg/PoseWithCovariance",
        &[nested("pose", "geometry_msgs/msg/Pose"), COVARIANCE],
    ),
    (
        "geometry_msgs/msg/Twist",
        &[
            nested("linear", "geometry_msgs/msg/Vector3"),
            nested("angular", "geometry_msgs/msg/Vector3"),
        ],
    ),
    (
        "geometry_msgs/msg/TwistWithCovariance",
        &[nested("twist", "geometry_msgs/msg/Twist"), COVARIANCE],
    ),
    (
        "nav_msgs/msg/Odometry",
        &[
            nested("header", "std_msgs/msg/Header"),
            plain("child_frame_id", STR),
            nested("pose", "geometry_msgs/msg/PoseWithCovariance"),
            nested("twist", "geometry_msgs/msg/TwistWithCovariance"),
        ],
    ),
    (
        "geometry_msgs/msg/Point32",
        &[plain("x", FLOAT), plain("y", FLOAT), plain("z", FLOAT)],
    ),
    (
        "geometry_msgs/msg/Polygon",
        &[sequence_of("points", "geometry_msgs/msg/Point32")],
    ),
    (
        "geometry_msgs/msg/PolygonStamped",
        &[
            nested("header", "std_msgs/msg/Header"),
            nested("polygon", "geometry_msgs/msg/Polygon"),
        ],
    ),
    (
        "sensor_msgs/msg/PointField",
        &[
            plain("name", STR),
            plain("offset", UINT32),
            plain("datatype", UINT8),
            plain("count", UINT32),
        ],
    ),
    (
        "sensor_msgs/msg/PointCloud2",
        &[
            nested("header", "std_msgs/msg/Header"),
            plain("height", UINT32),
            plain("width", UINT32),
            sequence_of("fields", "sensor_msgs/msg/PointField"),
            plain("is_bigendian", BOOLEAN),
            plain("point_step", UINT32),
            plain("row_step", UINT32),
            plain("data", UINT8 + field_type::SEQUENCE),
            plain("is_dense", BOOLEAN),
        ],
    ),
    (
        "sensor_msgs/msg/Image",
        &[
            nested("header", "std_msgs/msg/Header"),
            plain("height", UINT32),
            plain("width", UINT32),
            plain("encoding", STR),
            plain("is_bigendian", UINT8),
            plain("step", UINT32),
            plain("data", UINT8 + field_type::SEQUENCE),
        ],
    ),
    (
        "sensor_msgs/msg/RegionOfInterest",
        &[
            plain("x_offset", UINT32),
            plain("y_offset", UINT32),
            plain("height", UINT32),
            plain("width", UINT32),
            plain("do_rectify", BOOLEAN),
        ],
    ),
    (
        "sensor_msgs/msg/CameraInfo",
        &[
            nested("header", "std_msgs/msg/Header"),
            plain("height", UINT32),
            plain("width", UINT32),
            plain("distortion_model", STR),
            plain("d", DOUBLE + field_type::SEQUENCE),
            array_of("k", DOUBLE, 9),
            array_of("r", DOUBLE, 9),
            array_of("p", DOUBLE, 12),
            plain("binning_x", UINT32),
            plain("binning_y", UINT32),
            nested("roi", "sensor_msgs/msg/RegionOfInterest"),
        ],
    ),
];

fn fields_of(name: &str) -> Option<&'static [Field]> {
    DESCRIPTIONS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, f)| *f)
}

/// The names of the types `name` refers to, directly or not, sorted.
fn referenced(name: &str) -> Vec<&'static str> {
    let mut found: Vec<&'static str> = Vec::new();
    let mut todo = vec![name.to_string()];
    while let Some(n) = todo.pop() {
        for f in fields_of(&n).unwrap_or(&[]) {
            if !f.nested.is_empty() && !found.contains(&f.nested) {
                found.push(f.nested);
                todo.push(f.nested.to_string());
            }
        }
    }
    found.sort_unstable();
    found
}

fn individual_json(name: &str, fields: &[Field]) -> String {
    let fields: Vec<String> = fields
        .iter()
        .map(|f| {
            format!(
                "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": 0, \"nested_type_name\": \"{}\"}}}}",
                f.name, f.type_id, f.capacity, f.nested
            )
        })
        .collect();
    format!(
        "{{\"type_name\": \"{name}\", \"fields\": [{}]}}",
        fields.join(", ")
    )
}

/// The canonical JSON whose SHA-256 is the type hash of `name`; `None` for a type not described
/// here.
pub fn description_json(name: &str) -> Option<String> {
    let fields = fields_of(name)?;
    let refs: Vec<String> = referenced(name)
        .into_iter()
        .map(|r| individual_json(r, fields_of(r).unwrap_or(&[])))
        .collect();
    Some(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        individual_json(name, fields),
        refs.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sha2::{Digest, Sha256};

    fn hash_of(name: &str) -> String {
        let json = description_json(name).unwrap();
        let digest = Sha256::digest(json.as_bytes());
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        format!("RIHS01_{hex}")
    }

    #[test]
    fn hashes_are_those_of_the_descriptions() {
        for ty in [
            POINTCLOUD2,
            ODOMETRY,
            POLYGON_STAMPED,
            STRING,
            IMAGE,
            CAMERA_INFO,
        ] {
            assert_eq!(hash_of(ty.name), ty.hash, "{}", ty.name);
        }
    }

    #[test]
    fn hashes_match_the_published_strings() {
        // As rmw_zenoh's design document and `ros2 topic info -v` print them.
        assert_eq!(
            hash_of("std_msgs/msg/String"),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            hash_of("sensor_msgs/msg/PointCloud2"),
            "RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5"
        );
        // The hashes other rmw_zenoh clients carry for a camera's depth topics.
        assert_eq!(
            hash_of("sensor_msgs/msg/Image"),
            "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"
        );
        assert_eq!(
            hash_of("sensor_msgs/msg/CameraInfo"),
            "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275"
        );
    }

    #[test]
    fn unknown_types_have_no_description() {
        assert!(description_json("sensor_msgs/msg/Imu").is_none());
        assert!(description_json("").is_none());
    }

    #[test]
    fn the_json_is_rosidls_layout() {
        assert_eq!(
            description_json("std_msgs/msg/String").unwrap(),
            "{\"type_description\": {\"type_name\": \"std_msgs/msg/String\", \"fields\": [{\"name\": \"data\", \"type\": {\"type_id\": 17, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \"referenced_type_descriptions\": []}"
        );
        assert_eq!(
            referenced("nav_msgs/msg/Odometry"),
            [
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/PoseWithCovariance",
                "geometry_msgs/msg/Quaternion",
                "geometry_msgs/msg/Twist",
                "geometry_msgs/msg/TwistWithCovariance",
                "geometry_msgs/msg/Vector3",
                "std_msgs/msg/Header",
            ]
        );
    }

    #[test]
    fn dds_names() {
        assert_eq!(
            POINTCLOUD2.dds_name(),
            "sensor_msgs::msg::dds_::PointCloud2_"
        );
        assert_eq!(STRING.dds_name(), "std_msgs::msg::dds_::String_");
    }
}
