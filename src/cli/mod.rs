//! One file per subcommand; `common` holds what several share.

pub mod common;
pub mod config;
pub mod demo;
pub mod detect;
pub mod eval;
pub mod filter;
pub mod info;
pub mod run;
pub mod simulate;
pub mod track;
