//! `boomboxd.toml`: one file composing the box, feature, detector, capture, model, TDoA and output
//! settings. Every field has a default; an unknown field is an error. Each section follows the
//! project's config convention (`boombox_core::Config`); a default that belongs to another crate
//! (the capture's, the locator's) is taken from there, not written again.

use std::fmt::Write as _;
use std::path::PathBuf;

use boombox_core::{BoxDescription, Config};
use boombox_dsp::{DetectorConfig, FeatureConfig};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::tdoa::TdoaConfig;

/// Where the audio comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureConfig {
    /// The source: `wav:PATH`, `mcap:PATH`, `sim[:SEED[:DAY]]`, `alsa:NAME`, `cpal:HOST:NAME`,
    /// or several devices combined: `combine:SPEC=MAP;SPEC=MAP;...` (MAP: the box channel of each
    /// of the part's channels, `-` for one not used; e.g. `combine:alsa:hw:1=0;alsa:hw:2=1;...`).
    pub source: String,
    /// Drops the simulator source simulates.
    pub sim_drops: usize,
    /// Pace file and simulator sources at real time (as a live box would deliver them) instead of
    /// as fast as they read.
    pub realtime: bool,
    /// Seconds of audio the ring between a live device's callback and the pipeline holds.
    pub ring_seconds: f64,
    /// Stop a live source after this many frames (none: run until stopped).
    pub max_frames: Option<u64>,
    /// Play a file or simulator source this many times back to back as one stream (soak runs).
    pub repeat: usize,
    /// Seconds without audio after which a live device counts as lost and is reopened.
    pub stall_s: f64,
    /// Seconds a lost live device is tried again (backoff 0.1 s to 5 s) before the run fails.
    pub reopen_s: f64,
    /// Largest misalignment of a combined part against the first after their host timestamps, s:
    /// a drop's onsets further apart are not matched.
    pub combine_max_skew_s: f64,
}

impl Default for CaptureConfig {
    /// The simulator's box 0, and the capture crate's own defaults for how sources open.
    fn default() -> Self {
        let open = boombox_capture::OpenOptions::new(FeatureConfig::default().sample_rate, 4);
        Self {
            source: "sim:0".into(),
            sim_drops: open.sim_drops,
            realtime: false,
            ring_seconds: open.ring_seconds,
            max_frames: open.max_frames,
            repeat: 1,
            stall_s: open.stall_s,
            reopen_s: open.reopen_s,
            combine_max_skew_s: open.combine.max_skew_s,
        }
    }
}

impl Config for CaptureConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "[capture]";

    fn validate(&self) -> anyhow::Result<()> {
        if self.repeat == 0 {
            anyhow::bail!("[capture] repeat must be at least 1, got 0");
        }
        if self.sim_drops == 0 {
            anyhow::bail!("[capture] sim_drops must be at least 1, got 0");
        }
        for (field, v) in
            [("stall_s", self.stall_s), ("reopen_s", self.reopen_s), ("combine_max_skew_s", self.combine_max_skew_s)]
        {
            if !(v.is_finite() && v > 0.0) {
                anyhow::bail!("[capture] {field} must be a positive number of seconds, got {v}");
            }
        }
        let ring = self.ring_seconds;
        if !(ring.is_finite() && (0.05..=600.0).contains(&ring)) {
            anyhow::bail!("[capture] ring_seconds must lie in 0.05 ..= 600 s, got {ring}");
        }
        Ok(())
    }
}

/// The model bundle.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Directory holding the pose network `boombox_pose.onnx`, or the paper's `boombox_rgb.onnx`
    /// and/or `boombox_depth.onnx`; none: events and features only.
    pub dir: Option<PathBuf>,
    /// Which of its networks to run: "auto" (the pose network where the directory has one, else the
    /// paper's), "pose" or "paper".
    #[schemars(with = "String")]
    pub arch: boombox_infer::Arch,
}

impl Config for ModelConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "[model]";

    /// Checks that a directory, when given, is a path (what it holds is checked as it loads, on
    /// the machine that runs it).
    fn validate(&self) -> anyhow::Result<()> {
        not_empty("[model] dir", self.dir.as_ref())
    }
}

/// A path that is given must not be empty.
fn not_empty(field: &str, path: Option<&PathBuf>) -> anyhow::Result<()> {
    if path.is_some_and(|p| p.as_os_str().is_empty()) {
        anyhow::bail!("{field}: expected a path, got an empty one");
    }
    Ok(())
}

/// Where the outputs go (stdout always gets one JSON line per event).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// The MCAP log.
    pub mcap: Option<PathBuf>,
    /// A directory for each event's predicted images as PNG.
    pub png: Option<PathBuf>,
    /// One picture of the run (PNG): a row per event, the predicted images beside the true ones.
    pub grid: Option<PathBuf>,
    /// The Foxglove live view: a WebSocket server at this `HOST:PORT` (e.g. `127.0.0.1:8765`;
    /// port 0 picks a free one) with the MCAP log's channels.
    pub foxglove: Option<String>,
}

impl Config for OutputConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "[output]";

    /// Checks that each path given is one (whether it can be written is found when it is).
    fn validate(&self) -> anyhow::Result<()> {
        not_empty("[output] mcap", self.mcap.as_ref())?;
        not_empty("[output] png", self.png.as_ref())?;
        not_empty("[output] grid", self.grid.as_ref())?;
        if let Some(address) = &self.foxglove {
            host_port(address).map_err(|e| anyhow::anyhow!("[output] foxglove: {e}"))?;
        }
        Ok(())
    }
}

/// `HOST:PORT` split, the port a number (`[::1]:8765` for an IPv6 host).
pub fn host_port(address: &str) -> anyhow::Result<(String, u16)> {
    let parsed = address.rsplit_once(':').and_then(|(host, port)| Some((host, port.parse::<u16>().ok()?)));
    match parsed {
        Some((host, port)) if !host.is_empty() => {
            Ok((host.trim_start_matches('[').trim_end_matches(']').to_string(), port))
        }
        _ => anyhow::bail!("expected HOST:PORT (e.g. 127.0.0.1:8765), got {address:?}"),
    }
}

/// The largest ROS domain id (DDS maps a domain to UDP ports; ROS 2 allows 0 ..= 232).
pub const MAX_DOMAIN_ID: u32 = 232;

/// ROS 2 over Zenoh: the node rmw_zenoh robots see (ROS 2 Jazzy's wire format), published when a
/// Zenoh session is open (`--zenoh`, `[zenoh]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RosConfig {
    /// Publish the ROS 2 topics on the Zenoh session.
    pub enabled: bool,
    /// Publish the same topics over DDS as well (`--dds`; feature `dds`), for robots on a DDS rmw.
    pub dds: bool,
    /// The ROS domain (`ROS_DOMAIN_ID`): robots in another domain do not see the node.
    pub domain_id: u32,
    /// The node's namespace ("" or e.g. "/bin3"); its topics are `boombox/detections`,
    /// `boombox/pose`, `boombox/rgb` and `boombox/depth` under it, and `/tf_static`.
    pub namespace: String,
    /// The node's name.
    pub node: String,
    /// The frame the bin's frame hangs from in `/tf_static` (the robot's world or base frame).
    pub parent_frame: String,
    /// Where the bin's frame (the centre of its floor, x along its length, z up) lies in
    /// `parent_frame`: x, y, z in metres.
    pub bin_position: [f64; 3],
    /// The bin frame's rotation about the parent's z axis, radians.
    pub bin_yaw: f64,
}

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dds: false,
            domain_id: 0,
            namespace: String::new(),
            node: "boomboxd".into(),
            parent_frame: "world".into(),
            bin_position: [0.0; 3],
            bin_yaw: 0.0,
        }
    }
}

impl Config for RosConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "[ros]";

    /// Checks the names against ROS 2's rules (a node name is letters, digits and underscores, not
    /// starting with a digit; a namespace is such tokens after slashes).
    fn validate(&self) -> anyhow::Result<()> {
        let token = |t: &str| {
            !t.is_empty()
                && !t.starts_with(|c: char| c.is_ascii_digit())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        };
        if !token(&self.node) {
            anyhow::bail!("[ros] node: expected letters, digits and _, not starting with a digit, got {:?}", self.node);
        }
        let ns = &self.namespace;
        if !(ns.is_empty() || ns.starts_with('/') && ns[1..].split('/').all(token)) {
            anyhow::bail!("[ros] namespace: expected \"\" or /NAME[/NAME...] (letters, digits, _), got {ns:?}");
        }
        if self.parent_frame.starts_with('/') || !token(&self.parent_frame.replace('/', "_")) {
            anyhow::bail!(
                "[ros] parent_frame: expected a frame name like \"world\" (no leading /), got {:?}",
                self.parent_frame
            );
        }
        if self.domain_id > MAX_DOMAIN_ID {
            anyhow::bail!("[ros] domain_id: expected 0 ..= {MAX_DOMAIN_ID} (ROS_DOMAIN_ID), got {}", self.domain_id);
        }
        if !self.bin_position.iter().chain([&self.bin_yaw]).all(|v| v.is_finite()) {
            anyhow::bail!(
                "[ros] bin_position and bin_yaw must be finite, got {:?} and {}",
                self.bin_position,
                self.bin_yaw
            );
        }
        Ok(())
    }
}

/// Plain Zenoh for a fleet of bins: each event as JSON under `boombox/<site>/<bin>/...`, a
/// queryable with the bin's latest state, and a liveliness token while the bin runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FleetConfig {
    /// Publish the fleet's keys on the Zenoh session.
    pub enabled: bool,
    /// The site's name, one key chunk (no `/`, `*`, `$`, `?` or `#`).
    pub site: String,
    /// The bin's name within its site, one key chunk.
    pub bin: String,
}

impl Default for FleetConfig {
    fn default() -> Self {
        Self { enabled: true, site: "site".into(), bin: "bin0".into() }
    }
}

impl Config for FleetConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "[fleet]";

    fn validate(&self) -> anyhow::Result<()> {
        for (field, chunk) in [("site", &self.site), ("bin", &self.bin)] {
            if chunk.is_empty() || chunk.contains(['/', '*', '$', '?', '#']) {
                anyhow::bail!("[fleet] {field}: expected one key chunk (no / * $ ? #), got {chunk:?}");
            }
        }
        Ok(())
    }
}

/// The whole service configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceConfig {
    /// The box the service listens to (`[box]`: geometry, mics, camera, empty floor, block sizes):
    /// what the TDoA locator, the truth scores and the log's scene use, and what a simulated
    /// source simulates.
    #[serde(rename = "box")]
    pub description: BoxDescription,
    /// Log-mel features (must be the model's).
    pub features: FeatureConfig,
    /// The event detector.
    pub detector: DetectorConfig,
    /// The audio source.
    pub capture: CaptureConfig,
    /// The model bundle.
    pub model: ModelConfig,
    /// The TDoA locator of each event's first impact (works without a model).
    pub tdoa: TdoaConfig,
    /// Outputs.
    pub output: OutputConfig,
    /// The Zenoh session, as a full Zenoh config written in TOML (its JSON5 keys: `mode`,
    /// `connect.endpoints`, `listen.endpoints`, `scouting`, ...); `--zenoh ENDPOINT` adds to
    /// `connect.endpoints`. Empty (the default) and no `--zenoh`: no session.
    pub zenoh: toml::Table,
    /// ROS 2 over the Zenoh session.
    pub ros: RosConfig,
    /// The fleet's plain Zenoh keys.
    pub fleet: FleetConfig,
}

impl Config for ServiceConfig {
    type Error = anyhow::Error;
    const NAME: &'static str = "the boomboxd config";

    /// Checks every section, the error naming its table.
    fn validate(&self) -> anyhow::Result<()> {
        // The description's errors name their field from `box.`.
        self.description.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        self.features.validate().map_err(|e| anyhow::anyhow!("[features]: {e}"))?;
        self.detector.validate_with(&self.features).map_err(|e| anyhow::anyhow!("[detector]: {e}"))?;
        self.capture.validate()?;
        self.model.validate()?;
        self.tdoa.validate_for(&self.description, self.features.sample_rate)?;
        self.output.validate()?;
        self.ros.validate()?;
        self.fleet.validate()
    }
}

/// What `boomboxd config` says under an empty `[zenoh]`.
const ZENOH_UNSET: &str = "# not set: no Zenoh session (no ROS 2 topics, no fleet keys). A full Zenoh config in TOML, e.g.\n\
# mode = \"client\"\n\
# connect.endpoints = [\"tcp/127.0.0.1:7447\"]\n\
# (`run --zenoh ENDPOINT` adds to connect.endpoints.)\n";

impl ServiceConfig {
    /// How the capture section opens its source (at the features' rate and channels; a simulated
    /// source simulates `[box]`, with the simulator's defaults for the rest).
    pub fn open_options(&self) -> boombox_capture::OpenOptions {
        let c = &self.capture;
        let options = boombox_capture::OpenOptions {
            sim_drops: c.sim_drops,
            ring_seconds: c.ring_seconds,
            max_frames: c.max_frames,
            stall_s: c.stall_s,
            reopen_s: c.reopen_s,
            combine: boombox_capture::CombineOptions {
                max_skew_s: c.combine_max_skew_s,
                detector: self.detector.clone(),
            },
            ..boombox_capture::OpenOptions::new(self.features.sample_rate, self.features.channels)
        };
        #[cfg(feature = "sim")]
        let options = boombox_capture::OpenOptions {
            sim_config: boombox_sim::BoxConfig {
                description: self.description.clone(),
                ..boombox_sim::BoxConfig::default()
            },
            ..options
        };
        options
    }

    /// The config as TOML with every setting shown: a setting that is not set (an optional path, a
    /// frame limit) appears as a comment under its table saying what setting it would do.
    pub fn documented_toml(&self) -> anyhow::Result<String> {
        let text = self.to_toml()?;
        let tables: toml::Table = toml::from_str(&text)?;
        let schemas = [
            ("capture", schemars::schema_for!(CaptureConfig)),
            ("model", schemars::schema_for!(ModelConfig)),
            ("output", schemars::schema_for!(OutputConfig)),
            ("ros", schemars::schema_for!(RosConfig)),
            ("fleet", schemars::schema_for!(FleetConfig)),
        ];
        let mut out = String::new();
        for line in text.lines() {
            out.push_str(line);
            out.push('\n');
            if line == "[zenoh]" && self.zenoh.is_empty() {
                out.push_str(ZENOH_UNSET);
                continue;
            }
            let Some((table, schema)) = schemas.iter().find(|(name, _)| line == format!("[{name}]")) else {
                continue;
            };
            let set = tables.get(*table).and_then(toml::Value::as_table);
            let fields = schema.get("properties").and_then(|p| p.as_object()).into_iter().flatten();
            for (field, about) in fields.filter(|(f, _)| set.is_none_or(|t| !t.contains_key(f.as_str()))) {
                let what = about.get("description").and_then(|d| d.as_str()).unwrap_or_default();
                writeln!(out, "# {field}: not set. {}", what.split_whitespace().collect::<Vec<_>>().join(" "))?;
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_unknown_fields_are_refused() -> anyhow::Result<()> {
        let config = ServiceConfig::default();
        assert_eq!(ServiceConfig::from_toml(&config.to_toml()?)?, config);
        assert_eq!(ServiceConfig::from_toml("")?, config);
        let err = ServiceConfig::from_toml("[capture]\nsorce = \"sim\"\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.contains("sorce")), "{err:?}");
        let err = ServiceConfig::from_toml("[features]\nn_mels = 0\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.contains("[features]")), "{err:?}");
        Ok(())
    }

    #[test]
    fn robot_sections_are_checked_and_zenoh_takes_any_table() -> anyhow::Result<()> {
        let config = ServiceConfig::from_toml(
            "[zenoh]\nmode = \"client\"\nconnect.endpoints = [\"tcp/10.0.0.2:7447\"]\n\
             [ros]\nnamespace = \"/bin3\"\n[fleet]\nsite = \"lab\"\n[output]\nfoxglove = \"[::1]:8765\"\n",
        )?;
        assert_eq!(config.zenoh["connect"]["endpoints"][0].as_str(), Some("tcp/10.0.0.2:7447"));
        assert_eq!(ServiceConfig::from_toml(&config.to_toml()?)?, config);
        assert_eq!(host_port("[::1]:8765")?, ("::1".to_string(), 8765));
        for (text, says) in [
            ("[ros]\nnode = \"2d\"\n", "[ros] node"),
            ("[ros]\nnamespace = \"bin3\"\n", "[ros] namespace"),
            ("[ros]\nbin_yaw = nan\n", "[ros] bin_position and bin_yaw"),
            ("[ros]\ndomain_id = 233\n", "[ros] domain_id: expected 0 ..= 232 (ROS_DOMAIN_ID), got 233"),
            ("[ros]\nparent_frame = \"/world\"\n", "[ros] parent_frame"),
            ("[fleet]\nbin = \"a/b\"\n", "[fleet] bin"),
            ("[output]\nfoxglove = \"8765\"\n", "[output] foxglove: expected HOST:PORT"),
        ] {
            let err = ServiceConfig::from_toml(text).err().map(|e| format!("{e:#}")).unwrap_or_default();
            assert!(err.contains(says), "{text}: {err}");
        }
        let documented = ServiceConfig::default().documented_toml()?;
        assert!(documented.contains("[zenoh]\n# not set: no Zenoh session"), "{documented}");
        assert!(documented.contains("# foxglove: not set."), "{documented}");
        Ok(())
    }

    #[test]
    fn the_box_is_its_own_table() -> anyhow::Result<()> {
        let text = ServiceConfig::default().to_toml()?;
        for table in ["[box.geometry]", "[[box.mics.mics]]", "[box.camera]", "[box.background]", "[box.blocks]"] {
            assert!(text.contains(table), "{table} in {text}");
        }
        let config = ServiceConfig::from_toml("[box.geometry]\nlength = 0.3\n")?;
        assert_eq!(config.description.geometry.length, 0.3);
        let err = ServiceConfig::from_toml("[box.background]\nrgb = [0.0, -1.0, 0.0]\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.starts_with("box.background.rgb[1]: -1")), "{err:?}");
        let err = ServiceConfig::from_toml("[box.geometry]\nlenght = 0.3\n").err().map(|e| e.to_string());
        assert!(err.as_deref().is_some_and(|e| e.contains("lenght")), "{err:?}");
        Ok(())
    }
}
