//! `boomboxd devices`: each input device once, with the channel counts, rates and sample formats
//! it offers, and whether it can give the box's channels at the pipeline's rate on its own.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use boombox_capture::DeviceInfo;

/// The listing of `devices` for a pipeline of `channels` at `rate` Hz: a line per device and an
/// indented line of what it offers; a closing line when no device can give `channels` alone.
pub fn listing(devices: &[DeviceInfo], channels: usize, rate: u32) -> String {
    let mut out = String::new();
    if devices.is_empty() {
        return "no input devices found\n".into();
    }
    let mut usable = 0;
    for d in devices {
        let counts: BTreeSet<u16> = d.configs.iter().map(|c| c.0).collect();
        let formats: BTreeSet<&str> = d.configs.iter().map(|c| c.3.as_str()).collect();
        let (low, high) = d.configs.iter().fold((u32::MAX, 0), |(lo, hi), c| (lo.min(c.1), hi.max(c.2)));
        let fits = d.configs.iter().any(|c| usize::from(c.0) == channels && (c.1..=c.2).contains(&rate));
        usable += usize::from(fits);
        let _ = writeln!(out, "{}  {}", d.spec, d.description);
        if d.configs.is_empty() {
            let _ = writeln!(out, "    no input configurations reported");
            continue;
        }
        let verdict = if fits { "yes" } else { "no" };
        let _ = writeln!(
            out,
            "    {} ch, {low}..{high} Hz, {}; {channels} ch at {rate} Hz: {verdict}",
            ranges(&counts),
            formats.into_iter().collect::<Vec<_>>().join(" ")
        );
    }
    if usable == 0 {
        let _ = writeln!(
            out,
            "no device gives {channels} channels at {rate} Hz on its own: combine several \
             (`--source combine:SPEC=MAP;...`, see `boomboxd run --help`)"
        );
    }
    out
}

/// Channel counts as ranges: {1, 2, 3, 4, 6} -> "1-4, 6".
fn ranges(counts: &BTreeSet<u16>) -> String {
    let mut parts: Vec<(u16, u16)> = Vec::new();
    for &c in counts {
        match parts.last_mut() {
            Some((_, hi)) if *hi + 1 == c => *hi = c,
            _ => parts.push((c, c)),
        }
    }
    let text: Vec<String> =
        parts.into_iter().map(|(lo, hi)| if lo == hi { lo.to_string() } else { format!("{lo}-{hi}") }).collect();
    text.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device(spec: &str, configs: &[(u16, u32, u32, &str)]) -> DeviceInfo {
        DeviceInfo {
            spec: spec.into(),
            description: format!("{spec} card"),
            configs: configs.iter().map(|&(c, lo, hi, f)| (c, lo, hi, f.to_string())).collect(),
        }
    }

    #[test]
    fn each_device_is_one_entry_and_the_verdict_is_said() {
        // A device offering every count 1..=32 in four formats is two lines, not 128.
        let many: Vec<(u16, u32, u32, &str)> =
            (1..=32).flat_map(|c| ["I8", "I16", "I32", "F32"].map(|f| (c, 1, u32::MAX, f))).collect();
        let text = listing(&[device("alsa:null", &many)], 4, 44_100);
        assert_eq!(
            text,
            "alsa:null  alsa:null card\n    1-32 ch, 1..4294967295 Hz, F32 I16 I32 I8; 4 ch at 44100 Hz: yes\n"
        );
        let text = listing(&[device("alsa:hw:1", &[(1, 8000, 48_000, "I16"), (2, 8000, 48_000, "I16")])], 4, 44_100);
        assert!(text.contains("1-2 ch, 8000..48000 Hz, I16; 4 ch at 44100 Hz: no"), "{text}");
        assert!(text.contains("no device gives 4 channels at 44100 Hz on its own: combine several"), "{text}");
        assert_eq!(listing(&[], 4, 44_100), "no input devices found\n");
        assert_eq!(ranges(&[1, 2, 3, 4, 6, 8, 9].into_iter().collect()), "1-4, 6, 8-9");
    }
}
