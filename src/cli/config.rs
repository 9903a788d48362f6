//! `startrack config --sensor S [--config FILE]`: print the effective configuration as TOML.

use super::common::SensorArgs;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub sensor: SensorArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = args.sensor.load()?;
    out!("{}", config.to_toml());
    Ok(())
}
