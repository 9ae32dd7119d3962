//! The robot outputs. On one Zenoh session (feature `zenoh`): [`RosNode`], the ROS 2 node rmw_zenoh
//! robots see, and [`FleetBin`], the bin's plain Zenoh keys for a fleet; the session is opened from
//! the config's `[zenoh]` table, a full Zenoh config. Over DDS (feature `dds`): `DdsNode`, the same
//! ROS 2 topics for DDS-only sites. Both ROS outputs send the messages of [`ros_messages`].

#[cfg(feature = "dds")]
mod dds;
#[cfg(feature = "zenoh")]
mod fleet;
#[cfg(feature = "zenoh")]
mod ros;
pub mod ros_messages;

#[cfg(feature = "dds")]
pub use dds::DdsNode;
#[cfg(feature = "zenoh")]
pub use fleet::FleetBin;
#[cfg(feature = "zenoh")]
pub use ros::RosNode;

#[cfg(feature = "zenoh")]
use anyhow::Context;
#[cfg(feature = "zenoh")]
use zenoh::Wait;

#[cfg(feature = "zenoh")]
/// The Zenoh config of `[zenoh]` (a Zenoh config written in TOML). Multicast scouting is off unless
/// the table turns it on, as in rmw_zenoh's default: a bin finds its peers through the endpoints it
/// is given, not by chattering on the LAN.
pub fn zenoh_config(table: &toml::Table) -> anyhow::Result<zenoh::Config> {
    let mut json = serde_json::to_value(table).context("[zenoh] as JSON")?;
    let multicast = json.pointer("/scouting/multicast/enabled");
    if multicast.is_none() {
        let root = json.as_object_mut().context("[zenoh] is a table")?;
        let scouting = root.entry("scouting").or_insert_with(|| serde_json::json!({}));
        let scouting = table_of(scouting, "[zenoh] scouting")?;
        let multicast = scouting.entry("multicast").or_insert_with(|| serde_json::json!({}));
        let multicast = table_of(multicast, "[zenoh] scouting.multicast")?;
        multicast.insert("enabled".into(), serde_json::Value::Bool(false));
    }
    zenoh::Config::from_json5(&json.to_string()).map_err(|e| anyhow::anyhow!("[zenoh]: {e}"))
}

#[cfg(feature = "zenoh")]
/// `value` as a table, or an error naming `what` and what it is instead.
fn table_of<'a>(
    value: &'a mut serde_json::Value,
    what: &str,
) -> anyhow::Result<&'a mut serde_json::Map<String, serde_json::Value>> {
    let found = value.to_string();
    value.as_object_mut().with_context(|| format!("{what}: expected a table, got {found}"))
}

#[cfg(feature = "zenoh")]
/// Opens the session of `[zenoh]`.
pub fn open_session(table: &toml::Table) -> anyhow::Result<zenoh::Session> {
    let config = zenoh_config(table)?;
    let session = zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))?;
    let endpoints =
        table.get("connect").and_then(|c| c.get("endpoints")).map_or_else(|| "none".to_string(), |e| e.to_string());
    tracing::info!("Zenoh session {} open (connect: {endpoints})", session.zid());
    Ok(session)
}

#[cfg(feature = "zenoh")]
/// A Zenoh error as anyhow's, with what was being done.
fn zerr(doing: impl std::fmt::Display) -> impl FnOnce(zenoh::Error) -> anyhow::Error {
    move |e| anyhow::anyhow!("{doing}: {e}")
}

#[cfg(all(test, feature = "zenoh"))]
mod tests {
    use super::*;

    #[test]
    fn multicast_scouting_is_off_unless_asked_and_a_bad_table_is_named() -> anyhow::Result<()> {
        let table: toml::Table = toml::from_str("mode = \"client\"\nconnect.endpoints = [\"tcp/127.0.0.1:7447\"]\n")?;
        let config = zenoh_config(&table)?;
        assert_eq!(config.get_json("scouting/multicast/enabled").map_err(|e| anyhow::anyhow!("{e}"))?, "false");
        assert_eq!(config.get_json("mode").map_err(|e| anyhow::anyhow!("{e}"))?, "\"client\"");
        let on: toml::Table = toml::from_str("scouting.multicast.enabled = true\n")?;
        assert_eq!(
            zenoh_config(&on)?.get_json("scouting/multicast/enabled").map_err(|e| anyhow::anyhow!("{e}"))?,
            "true"
        );
        let bad: toml::Table = toml::from_str("mode = \"broker\"\n")?;
        let err = zenoh_config(&bad).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err.starts_with("[zenoh]"), "{err}");
        Ok(())
    }
}
