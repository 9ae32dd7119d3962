//! [`FleetBin`]: one bin's plain Zenoh keys. Each event goes out as JSON under
//! `boombox/<site>/<bin>/event` (the event's JSON line) and `.../pose` (the pick), its predicted
//! images as PNG under `.../rgb` and `.../depth` (16-bit grey, mm); a queryable on
//! `boombox/<site>/<bin>/*` answers with the latest of each, and a liveliness token
//! `boombox/<site>/<bin>` lives while the bin runs. A fleet is then one Zenoh router:
//! `get("boombox/**/pose")` returns every bin's latest pick, and `liveliness().get("boombox/**")`
//! every bin that runs (`docs/fleet.md`).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, PoisonError};

use anyhow::Context;
use boombox_mcap::PoseMessage;
use serde::Serialize;
use zenoh::Wait;
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::query::Queryable;

use super::zerr;
use crate::config::FleetConfig;
use crate::sinks::{Pick, Report, ServiceTopics, Sink, prediction_pngs};

/// The pick as the fleet sees it (`.../pose`, JSON): which bin, the pose and the block as it lies.
#[derive(Debug, Serialize)]
struct BinPose<'a> {
    site: &'a str,
    bin: &'a str,
    /// The frame of the numbers: the bin's floor centre, x along its length, z up.
    frame_id: &'a str,
    #[serde(flatten)]
    pose: &'a PoseMessage,
    /// The block's centre, metres (z: half the height it stands).
    centre: [f64; 3],
    /// The block's extents along its own axes, metres.
    size: [f64; 3],
}

/// The latest payload of each key, for the queryable.
type Latest = Arc<Mutex<BTreeMap<String, (Vec<u8>, Encoding)>>>;

/// One bin's fleet keys on a Zenoh session.
pub struct FleetBin {
    prefix: String,
    config: FleetConfig,
    topics: ServiceTopics,
    publishers: BTreeMap<&'static str, Publisher<'static>>,
    latest: Latest,
    _queryable: Queryable<()>,
    _token: LivelinessToken,
    /// The session the keys are declared on (they hold it weakly): last, so they go first.
    _session: zenoh::Session,
}

impl FleetBin {
    /// Declares the bin's publishers, queryable and liveliness token on `session`.
    pub fn declare(session: &zenoh::Session, config: &FleetConfig, topics: ServiceTopics) -> anyhow::Result<Self> {
        let prefix = format!("boombox/{}/{}", config.site, config.bin);
        let mut publishers = BTreeMap::new();
        for (name, encoding) in [
            ("event", Encoding::APPLICATION_JSON),
            ("pose", Encoding::APPLICATION_JSON),
            ("rgb", Encoding::IMAGE_PNG),
            ("depth", Encoding::IMAGE_PNG),
        ] {
            let key = format!("{prefix}/{name}");
            let publisher = session
                .declare_publisher(key.clone())
                .encoding(encoding)
                .wait()
                .map_err(zerr(format!("declaring {key}")))?;
            publishers.insert(name, publisher);
        }
        let latest: Latest = Arc::default();
        let answers = Arc::clone(&latest);
        let queryable = session
            .declare_queryable(format!("{prefix}/*"))
            .callback(move |query| {
                let latest = answers.lock().unwrap_or_else(PoisonError::into_inner);
                for (key, (payload, encoding)) in latest.iter() {
                    let Ok(key) = KeyExpr::try_from(key.as_str()) else { continue };
                    if query.key_expr().intersects(&key)
                        && let Err(e) = query.reply(key, payload.clone()).encoding(encoding.clone()).wait()
                    {
                        tracing::warn!("answering a query on {}: {e}", query.key_expr());
                    }
                }
            })
            .wait()
            .map_err(zerr(format!("declaring the queryable {prefix}/*")))?;
        let token = session
            .liveliness()
            .declare_token(prefix.clone())
            .wait()
            .map_err(zerr(format!("declaring the liveliness token {prefix}")))?;
        tracing::info!("fleet keys under {prefix}/ (event, pose, rgb, depth; queryable {prefix}/*)");
        Ok(Self {
            prefix,
            config: config.clone(),
            topics,
            publishers,
            latest,
            _queryable: queryable,
            _token: token,
            _session: session.clone(),
        })
    }

    fn put(&self, name: &'static str, payload: Vec<u8>) -> anyhow::Result<()> {
        let publisher = self.publishers.get(name).with_context(|| format!("no publisher {name}"))?;
        let key = format!("{}/{name}", self.prefix);
        publisher.put(payload.clone()).wait().map_err(zerr(format!("publishing {key}")))?;
        self.latest.lock().unwrap_or_else(PoisonError::into_inner).insert(key, (payload, publisher.encoding().clone()));
        Ok(())
    }
}

impl Sink for FleetBin {
    fn name(&self) -> String {
        format!("the Zenoh fleet keys {}/", self.prefix)
    }

    fn event(&mut self, report: &Report<'_>) -> anyhow::Result<()> {
        self.put("event", serde_json::to_vec(report.line)?)?;
        if let Some(pick) = Pick::of(report.output, self.topics.blocks()) {
            let pose = BinPose {
                site: &self.config.site,
                bin: &self.config.bin,
                frame_id: boombox_mcap::topics::BOX_FRAME_ID,
                pose: &pick.pose,
                centre: pick.block.centre,
                size: pick.block.size,
            };
            self.put("pose", serde_json::to_vec(&pose)?)?;
        }
        if let Some(p) = &report.output.prediction {
            let (rgb, depth) = prediction_pngs(p)?;
            for (name, png) in [("rgb", rgb), ("depth", depth)] {
                if let Some(png) = png {
                    self.put(name, png)?;
                }
            }
        }
        Ok(())
    }
}
