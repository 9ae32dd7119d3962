//! The top-level simulator: box config, standalone drops, sessions written as MCAP and read back,
//! data sets. Short sessions (few drops, short spans) keep the run time small.

use std::io::Cursor;
use std::path::PathBuf;

use boombox_core::{SampleClock, Shape, Surface, TomlError};
use boombox_sim::{
    BoxConfig, Config, DatasetOptions, DropSimulator, SimError, session_file_name, session_shapes, simulate_dataset,
    simulate_drop, simulate_session, simulate_session_to,
};

/// A box with short drops and gaps (the physics and acoustics are the default ones).
fn short_config(drops: usize) -> BoxConfig {
    let mut config = BoxConfig::default();
    config.session.lead_in_s = 0.1;
    config.session.drop_s = 1.0;
    config.session.gap_s = [0.05, 0.3];
    config.session.drops = drops;
    config
}

fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("boombox_sim_pipeline_{}_{name}", std::process::id()))
}

fn peak(x: &[i16]) -> i32 {
    x.iter().map(|&v| i32::from(v).abs()).max().unwrap_or(0)
}

fn rms(x: &[i16]) -> f64 {
    (x.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

#[test]
fn box_config_toml_round_trip_with_changed_values() {
    let mut config = BoxConfig { sample_rate: 48_000, ..BoxConfig::default() };
    config.session.drops = 12;
    config.session.gap_s = [0.1, 0.2];
    config.dynamics.dt = 5e-4;
    config.sensor.mains_hz = vec![60.0];
    config.clock.enabled = true;
    config.render.supersampling = 2;
    config.description.mics.mics[1].along = 0.02;
    let text = config.to_toml().expect("writes");
    let back = BoxConfig::from_toml(&text).expect("parses back");
    assert_eq!(back, config, "{text}");
    // A partial file keeps the other defaults.
    let partial = BoxConfig::from_toml("sample_rate = 48000\n[session]\ndrops = 9\n").expect("parses");
    assert_eq!(partial.sample_rate, 48_000);
    assert_eq!(partial.session.drops, 9);
    assert_eq!(partial.session.drop_s, BoxConfig::default().session.drop_s);
    assert_eq!(partial.dynamics, BoxConfig::default().dynamics);
}

#[test]
fn box_config_errors_name_the_field() {
    let err = BoxConfig::from_toml("[session]\ndrop_s = -1.0\n").expect_err("negative drop_s");
    assert!(matches!(&err, SimError::InvalidConfig { field, .. } if *field == "session.drop_s"), "{err}");
    assert!(err.to_string().contains("-1"), "{err}");

    let err = BoxConfig::from_toml("[session]\ngap_s = [1.0, 0.5]\n").expect_err("inverted gap");
    assert!(matches!(&err, SimError::InvalidConfig { field, .. } if *field == "session.gap_s"), "{err}");

    let err = BoxConfig::from_toml("[dynamics]\ndt = 0.5\n").expect_err("huge dt");
    assert!(matches!(&err, SimError::InvalidConfig { field, .. } if *field == "dynamics.dt"), "{err}");
    assert!(err.to_string().contains("dynamics.dt"), "{err}");

    let err = BoxConfig::from_toml("[render]\nsupersampling = 0\n").expect_err("no rays");
    assert!(matches!(&err, SimError::InvalidConfig { field, .. } if *field == "render.supersampling"), "{err}");

    let err = BoxConfig::from_toml("sample_rate = 100\n").expect_err("low rate");
    assert!(matches!(&err, SimError::InvalidConfig { field, .. } if *field == "sample_rate"), "{err}");

    let err = BoxConfig::from_toml("[session]\ndrops_per_session = 3\n").expect_err("unknown field");
    assert!(matches!(err, SimError::Toml(_)) && err.to_string().contains("drops_per_session"), "{err}");

    let mut config = BoxConfig::default();
    config.description.blocks.large_cuboid = [0.2, 0.025, 0.025];
    let err = config.validate().expect_err("the stick does not fit");
    assert!(
        matches!(&err, SimError::Core(boombox_core::CoreError::InvalidField { field, .. }) if field == "box.blocks.large_cuboid"),
        "{err}"
    );
    assert!(DropSimulator::new(&config, 0, 0).is_err(), "the simulator refuses an invalid config");
}

#[test]
fn shapes_are_balanced_and_shuffled_by_the_seed() {
    let count = |shapes: &[Shape]| Shape::ALL.map(|s| shapes.iter().filter(|&&x| x == s).count());
    assert_eq!(count(&session_shapes(0, 0, 315)), [105, 105, 105]);
    assert_eq!(count(&session_shapes(3, 1, 10)), [4, 3, 3]);
    assert_eq!(count(&session_shapes(3, 1, 2)), [1, 1, 0]);
    assert_eq!(session_shapes(5, 2, 30), session_shapes(5, 2, 30), "a pure function of the seed");
    assert_ne!(session_shapes(5, 2, 30), session_shapes(5, 3, 30), "sessions differ");
    assert_ne!(session_shapes(5, 2, 30), session_shapes(6, 2, 30), "seeds differ");
    let ordered: Vec<Shape> = (0..30).map(|i| Shape::ALL[i % 3]).collect();
    assert_ne!(session_shapes(5, 2, 30), ordered, "shuffled");
}

#[test]
fn standalone_drop_is_deterministic_and_consistent() {
    let config = short_config(1);
    let fs = f64::from(config.sample_rate);
    for (shape, drop_id) in [(Shape::Cube, 0), (Shape::LargeCuboid, 7)] {
        let drop = simulate_drop(&config, 11, shape, drop_id).expect("drop");
        let again = simulate_drop(&config, 11, shape, drop_id).expect("drop");
        assert_eq!(drop, again, "same seed, same drop");

        let lead = (config.session.lead_in_s * fs).round() as usize;
        let after = (config.session.drop_s * fs).round() as usize;
        assert_eq!((drop.drop_id, drop.shape, drop.sample_rate), (drop_id, shape, config.sample_rate));
        assert_eq!(drop.size, config.block_size(shape));
        assert_eq!(drop.release_sample, lead);
        assert_eq!(drop.audio.len(), 4);
        assert!(drop.audio.iter().all(|c| c.len() == lead + after));

        // Impacts: in time order, after the release, on the bin's surfaces.
        assert!(!drop.impacts.is_empty(), "a drop makes sound");
        assert!(drop.impacts.windows(2).all(|w| w[0].time <= w[1].time), "{:?}", drop.impacts);
        assert!(drop.impacts.iter().all(|i| i.time > 0.0 && i.impulse > 0.0));
        // The fall takes at least sqrt(2 (h_min - half-diagonal) / g) with a downward start speed
        // of at most 0.5 m/s: the recording before the first impact is noise and hum only.
        // Peaks are at least -25 dBFS (1843), hum at most -40 dBFS rms (328), noise -65 dBFS (18).
        let first = drop.impacts[0].time;
        let onset = lead + (first * fs) as usize;
        let quiet = drop.audio.iter().map(|c| rms(&c[..lead])).fold(0.0, f64::max);
        let loud = drop.audio.iter().map(|c| peak(&c[onset - 64..(onset + 2048).min(c.len())])).max().unwrap_or(0);
        assert!(f64::from(loud) > 4.0 * quiet, "impact peak {loud} vs lead-in rms {quiet}");
        assert!(quiet > 0.0, "noise and hum run before the release");
        let lead_peak = drop.audio.iter().map(|c| peak(&c[..lead])).max().unwrap_or(0);
        assert!(loud > 2 * lead_peak, "impact peak {loud} vs lead-in peak {lead_peak}");

        // The resting pose lies inside the bin; the labels follow from it.
        let g = &config.description.geometry;
        let p = drop.pose.position;
        assert!(p[0].abs() < g.length / 2.0 && p[1].abs() < g.width / 2.0, "{p:?}");
        assert!(p[2] > 0.0 && p[2] < g.height, "{p:?}");
        assert_eq!((drop.planar.x, drop.planar.y), (p[0], p[1]));
        assert_eq!(drop.planar.yaw, drop.pose.yaw());
        assert!((0.0..std::f64::consts::PI).contains(&drop.planar.yaw));
        assert_eq!(drop.face_up, drop.pose.up_face());
        if shape == Shape::Cube {
            assert_eq!(drop.yaw_period, std::f64::consts::FRAC_PI_2);
        }
        assert!(drop.settle_time > first && drop.settle_time <= config.dynamics.max_time);

        // The image: a non-empty mask that contains the projection of the block's centre.
        let cam = &config.description.camera;
        assert_eq!((drop.image.width, drop.image.height), (cam.width, cam.height_px));
        assert_eq!(drop.image.rgb.len(), cam.pixel_count() * 3);
        let covered = drop.image.mask.iter().filter(|&&m| m != 0).count();
        assert!(covered > 10, "mask has {covered} pixels");
        if let Some([u, v]) = cam.project(p)
            && (1.0..f64::from(cam.width) - 1.0).contains(&u)
            && (1.0..f64::from(cam.height_px) - 1.0).contains(&v)
        {
            let i = v as usize * cam.width as usize + u as usize;
            assert!(drop.image.coverage[i] > 0.0, "centre pixel ({u}, {v}) is not covered");
        }

        // Truth in mcap terms.
        let truth = drop.truth(1_000);
        assert_eq!(truth.pose.drop_id, drop_id);
        let q = truth.pose.orientation;
        assert_eq!([q.w, q.x, q.y, q.z], drop.pose.rotation.to_wxyz(), "the truth holds the pose's rotation");
        assert_eq!(truth.impacts.len(), drop.impacts.len());
        assert_eq!(truth.impacts[0].time_ns, 1_000 + (first * 1e9).round() as u64);
        assert_eq!(truth.pose.settle_time_ns, 1_000 + (drop.settle_time * 1e9).round() as u64);
    }
    // Other drops differ; other sessions of the seed are other days of the same box, another
    // seed is another box.
    let a = simulate_drop(&config, 11, Shape::Cube, 0).expect("drop");
    let b = simulate_drop(&config, 11, Shape::Cube, 1).expect("drop");
    assert_ne!(a.pose, b.pose);
    let s0 = DropSimulator::new(&config, 11, 0).expect("session");
    let s1 = DropSimulator::new(&config, 11, 1).expect("session");
    let other = DropSimulator::new(&config, 12, 0).expect("session");
    assert_eq!(s0.materials(), s1.materials());
    assert_eq!(s0.acoustics().mics, s1.acoustics().mics);
    assert_ne!(s0.materials(), other.materials());
    assert_ne!(s0.acoustics().mics, other.acoustics().mics);
}

#[test]
fn surface_names_are_the_serde_names() {
    use boombox_core::Wall;
    assert_eq!(serde_json::to_string(&Surface::Floor).expect("json"), "\"floor\"");
    for wall in Wall::BY_CHANNEL {
        let json = serde_json::to_string(&wall).expect("json");
        assert_eq!(serde_json::to_string(&Surface::Wall(wall)).expect("json"), json);
    }
}

#[test]
fn session_round_trips_through_the_reader() {
    let config = short_config(4);
    let (seed, session_id) = (21, 3);
    let path = temp_path("session.mcap");
    let mut calls = Vec::new();
    let summary =
        simulate_session(&config, seed, session_id, &path, &mut |done, total| calls.push((done, total))).expect("sim");
    assert_eq!(calls, vec![(1, 4), (2, 4), (3, 4), (4, 4)]);
    let session = boombox_mcap::read_session(&path).expect("reads back");
    let bytes = std::fs::read(&path).expect("file");
    std::fs::remove_file(&path).ok();

    assert_eq!((summary.path.as_path(), summary.session_id, summary.drops), (path.as_path(), session_id, 4));
    assert_eq!(summary.per_shape.iter().sum::<usize>(), 4);
    assert!(summary.per_shape.iter().all(|&n| n >= 1), "{:?}", summary.per_shape);
    assert_eq!((session.sample_rate, session.channels, session.audio_start_ns), (44_100, 4, 0));
    assert!(session.gaps.is_empty(), "one continuous stream");

    // The box config comes back.
    let toml = session.box_config().expect("box config metadata");
    assert_eq!(BoxConfig::from_toml(toml).expect("parses"), config);
    let record = session.session_record().expect("session record");
    assert_eq!(record.get("box_seed").map(String::as_str), Some("21"));
    assert_eq!(record.get("session_id").map(String::as_str), Some("3"));
    let day: boombox_sim::DayDraw = serde_json::from_str(&record["day"]).expect("the day's draws as JSON");
    assert_eq!((day.box_seed, day.session_id), (21, 3));
    let built: boombox_sim::BoxDraw = serde_json::from_str(&record["box"]).expect("the box's draws as JSON");
    assert_eq!(built, boombox_sim::BoxDraw::draw(&config, 21));

    // One image pair and one truth per drop, at release + settle time on the sample clock; the
    // audio is the sum of the drops' spans (gap + max(drop_s, settle)).
    assert_eq!((session.rgb.len(), session.depth.len(), session.truth.len()), (4, 4, 4));
    let sim = DropSimulator::new(&config, seed, session_id).expect("sim");
    let shapes = session_shapes(seed, session_id, 4);
    let fs = f64::from(config.sample_rate);
    let samples = |t: f64| (t * fs).round() as u64;
    let clock = SampleClock::new(44_100, 0);
    let mut frame = 0u64;
    for (i, &shape) in shapes.iter().enumerate() {
        let id = i as u64;
        let gap = sim.gap(id);
        assert!((config.session.gap_s[0]..=config.session.gap_s[1]).contains(&gap));
        let standalone = DropSimulator::new(&config, seed, session_id).expect("sim").simulate(shape, id).expect("drop");
        let release = frame + samples(gap);
        // The first sample at or after the settle time (a thousandth of a sample to spare).
        let settled = (standalone.settle_time * fs + 1e-3).ceil() as u64;
        let image_frame = release + settled;
        let truth = &session.truth[i];
        assert_eq!((truth.pose.drop_id, truth.pose.shape), (id, shape));
        assert_eq!(truth.pose.x, standalone.planar.x, "the session's drop is the standalone drop");
        assert_eq!(session.rgb[i].time_ns, clock.frame_to_ns(image_frame));
        assert_eq!(session.depth[i].time_ns, session.rgb[i].time_ns);
        assert_eq!(session.rgb[i].rgb, standalone.image.rgb, "image of drop {i}");
        assert_eq!(session.depth[i].depth_mm, standalone.image.depth_mm);
        let settle_ns = clock.frame_to_ns(release) + (standalone.settle_time * 1e9).round() as u64;
        assert_eq!(truth.pose.settle_time_ns, settle_ns);
        assert!(session.rgb[i].time_ns >= settle_ns, "drop {i}: the image is taken once the block has settled");
        let t0 = truth.impacts[0].time_ns;
        assert_eq!(t0, clock.frame_to_ns(release) + (standalone.impacts[0].time * 1e9).round() as u64);
        assert_eq!(truth.impacts[0].surface, standalone.impacts[0].surface);
        // The first impact is heard where the truth says (well above the gap's noise).
        let onset = session.frame_of_time(t0).expect("impact inside the audio");
        // Peaks are at least -25 dBFS (1843), hum at most -40 dBFS rms (328), noise -65 dBFS (18).
        let gap_rms = (0..4).map(|c| rms(&session.audio[c][frame as usize..release as usize])).fold(0.0, f64::max);
        let loud = (0..4).map(|c| peak(&session.audio[c][onset - 64..onset + 2048])).max().unwrap_or(0);
        assert!(f64::from(loud) > 4.0 * gap_rms, "drop {i}: impact {loud}, gap rms {gap_rms}");
        assert!(gap_rms > 0.0, "noise and hum go on in the gaps");
        frame = release + samples(config.session.drop_s).max(settled + 1);
    }
    assert_eq!(session.frames() as u64, frame);
    assert!((summary.duration_s - frame as f64 / fs).abs() < 1e-9);

    // Deterministic: the same session written to memory has the same bytes.
    let (out, again) = simulate_session_to(&config, seed, session_id, &shapes, Cursor::new(Vec::new()), &mut |_, _| {})
        .expect("in memory");
    assert_eq!(out.into_inner(), bytes, "same seed, same file");
    assert_eq!(again.per_shape, summary.per_shape);
}

#[test]
fn other_seeds_give_other_sessions_and_the_dataset_names_its_files() {
    let config = short_config(2);
    let dir = temp_path("dataset");
    let done = std::sync::atomic::AtomicUsize::new(0);
    let options = DatasetOptions { seed: 5, sessions: 2, drops: None };
    let summaries = simulate_dataset(&config, &options, &dir, &|d: usize, total: usize| {
        assert_eq!(total, 4);
        done.fetch_max(d, std::sync::atomic::Ordering::Relaxed);
    })
    .expect("dataset");
    assert_eq!(done.into_inner(), 4);
    assert_eq!(summaries.len(), 2);
    let files: Vec<Vec<u8>> = (0..2u64)
        .map(|s| {
            assert_eq!(summaries[s as usize].session_id, s);
            assert_eq!(summaries[s as usize].path, dir.join(session_file_name(s)));
            std::fs::read(dir.join(session_file_name(s))).expect("session file")
        })
        .collect();
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(session_file_name(7), "session_007.mcap");
    assert_ne!(files[0], files[1], "sessions differ");
    let a = boombox_mcap::read_session_bytes(&files[0]).expect("reads");
    let b = boombox_mcap::read_session_bytes(&files[1]).expect("reads");
    assert_ne!(a.truth[0].pose, b.truth[0].pose);
    // The data set's session 1 is the session simulated on its own.
    let shapes = session_shapes(5, 1, 2);
    let (out, _) =
        simulate_session_to(&config, 5, 1, &shapes, Cursor::new(Vec::new()), &mut |_, _| {}).expect("in memory");
    assert_eq!(out.into_inner(), files[1]);
}

#[test]
fn file_errors_keep_the_os_error_as_their_source() {
    let config = short_config(1);
    let missing = temp_path("no_such_dir").join("session.mcap");
    let err = simulate_session(&config, 1, 0, &missing, &mut |_, _| {}).expect_err("no directory");
    let SimError::Io { path, action, source } = &err else { panic!("expected SimError::Io, got {err:?}") };
    assert_eq!((path, *action, source.kind()), (&missing, "create", std::io::ErrorKind::NotFound));
    let chained = std::error::Error::source(&err).and_then(|s| s.downcast_ref::<std::io::Error>());
    assert!(chained.is_some_and(|e| e.kind() == std::io::ErrorKind::NotFound), "{err}");
    assert!(err.to_string().contains("no_such_dir") && err.to_string().contains("cannot create"), "{err}");

    let err = BoxConfig::from_toml("[session]\ndrops = \"many\"\n").expect_err("a string for a count");
    assert!(matches!(&err, SimError::Toml(TomlError::Parse { config: "BoxConfig", .. })), "{err:?}");
    assert!(err.to_string().contains("drops"), "{err}");
}
