//! One file per subcommand; `common` holds what several share.

/// `print!` to standard output, except that a closed pipe (`startrack info rec.mcap | head`) ends the
/// program quietly with status 0, as other command-line tools do, and any other write error ends it
/// with a one-line error (std's `print!` panics on both).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout().lock(), $($arg)*) {
            $crate::cli::stdout_failed(e);
        }
    }};
}

/// [`out!`] with a newline.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($arg)*) {
            $crate::cli::stdout_failed(e);
        }
    }};
}

// Both are in scope in the subcommand modules below by textual order (`macro_rules!` scoping).

/// Ends the program after a failed write to standard output: quietly on a closed pipe.
pub(crate) fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("startrack: error: writing to standard output: {e}");
    std::process::exit(1);
}

pub mod bench_scenes;
pub mod calibrate;
pub mod common;
pub mod config;
pub mod demo;
pub mod demo_fusion;
pub mod detect;
pub mod eval;
pub mod filter;
pub mod info;
#[cfg(feature = "zenoh")]
pub mod replay;
pub mod run;
#[cfg(feature = "zenoh")]
pub mod serve;
pub mod simulate;
pub mod track;
pub mod track_fused;
