//! RIHS01 type hashes (REP-2016), per ROS 2 distribution.
//!
//! A type hash is part of every rmw_zenoh key expression: a subscriber only hears a publisher
//! whose type hash is the same. Hashes depend on the type's whole definition (nested types
//! included) and can change between distributions, so the table has one column per
//! [`Distro`]. The values are those of rosbags 0.11.9 (`typestore.hash_rihs01` on
//! `get_typestore(Stores.ROS2_JAZZY)`, vision_msgs 4.x registered from its `.msg` files), which
//! agree with rosidl's (`std_msgs/msg/String` is the example of rmw_zenoh's design document);
//! `tests/check_with_rosbags.py` recomputes every row.

/// A ROS 2 distribution: one column of the type-hash table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Distro {
    /// ROS 2 Jazzy Jalisco (May 2024, LTS).
    Jazzy,
}

impl Distro {
    /// Every distribution the table has a column for.
    pub const ALL: [Distro; 1] = [Distro::Jazzy];

    /// The distribution's lowercase name (`jazzy`).
    pub fn name(self) -> &'static str {
        match self {
            Distro::Jazzy => "jazzy",
        }
    }

    /// The distribution's column in [`TYPE_HASHES`].
    const fn column(self) -> usize {
        match self {
            Distro::Jazzy => 0,
        }
    }
}

/// One row per type: the ROS type name, then its RIHS01 hash in each distribution, in the order
/// of [`Distro::ALL`].
pub const TYPE_HASHES: &[(&str, [&str; Distro::ALL.len()])] = &[
    ("builtin_interfaces/msg/Time", ["RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"]),
    ("std_msgs/msg/Header", ["RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"]),
    ("std_msgs/msg/String", ["RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"]),
    ("geometry_msgs/msg/Point", ["RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"]),
    ("geometry_msgs/msg/Vector3", ["RIHS01_cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d"]),
    ("geometry_msgs/msg/Quaternion", ["RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684"]),
    ("geometry_msgs/msg/Pose", ["RIHS01_d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa"]),
    ("geometry_msgs/msg/PoseStamped", ["RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"]),
    (
        "geometry_msgs/msg/PoseWithCovariance",
        ["RIHS01_9a7c0fd234b7f45c6098745ecccd773ca1085670e64107135397aee31c02e1bb"],
    ),
    ("geometry_msgs/msg/Transform", ["RIHS01_beb83fbe698636351461f6f35d1abb20010c43d55374d81bd041f1ba2581fddc"]),
    ("geometry_msgs/msg/TransformStamped", ["RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206"]),
    ("tf2_msgs/msg/TFMessage", ["RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"]),
    ("sensor_msgs/msg/Image", ["RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"]),
    ("vision_msgs/msg/ObjectHypothesis", ["RIHS01_51da43cec11c01957a64d1e05a24acd18aae7745ec30b74348ad5f6d634f7f90"]),
    (
        "vision_msgs/msg/ObjectHypothesisWithPose",
        ["RIHS01_41c12344c0396c48b81df12467c192d99b2a0eb1463c5c37194e4223251c80bc"],
    ),
    ("vision_msgs/msg/BoundingBox3D", ["RIHS01_bbb73a65c163d7f9bb29009c7bde9f7faa576bd2d23299c4511d19230dab4698"]),
    ("vision_msgs/msg/Detection3D", ["RIHS01_ddd703be132ab0b69d33121f1bb034132bfbb3b0ac5f9fb1516005ba1c8a265b"]),
    ("vision_msgs/msg/Detection3DArray", ["RIHS01_793f5eab9595ac1c0da07873cc859db42eae51f0ee76056db8562515d830e018"]),
];

/// The RIHS01 hash of `type_name` (`package/msg/Name`) in `distro`, `None` for a type the table
/// does not have.
pub fn type_hash(distro: Distro, type_name: &str) -> Option<&'static str> {
    TYPE_HASHES.iter().find(|(name, _)| *name == type_name).map(|(_, hashes)| hashes[distro.column()])
}

/// Every `(type name, hash)` of `distro`'s column.
pub fn type_hashes(distro: Distro) -> impl Iterator<Item = (&'static str, &'static str)> {
    TYPE_HASHES.iter().map(move |(name, hashes)| (*name, hashes[distro.column()]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_are_rihs01_and_names_unique() {
        for distro in Distro::ALL {
            for (name, hash) in type_hashes(distro) {
                let hex = hash.strip_prefix("RIHS01_").unwrap_or("");
                assert!(
                    hex.len() == 64 && hex.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)),
                    "{} {name}: {hash:?}",
                    distro.name()
                );
                assert_eq!(TYPE_HASHES.iter().filter(|(n, _)| *n == name).count(), 1, "{name} twice");
            }
        }
        assert_eq!(type_hash(Distro::Jazzy, "std_msgs/msg/Bool"), None);
    }
}
