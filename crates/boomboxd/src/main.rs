//! `boomboxd`: listens to the box, detects each drop, runs the model bundle and reports what lies
//! in the bin and where — one JSON line per event on stdout, an MCAP log, PNG images. The command
//! line and every job live in the library ([`boomboxd::cli`]).

fn main() -> std::process::ExitCode {
    boomboxd::cli::main()
}
