//! `foresee config …`: the resolved configuration.

use crate::config::Config;
use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// Show the configuration.
#[derive(Debug, Subcommand)]
pub enum ConfigCommand {
    /// Print the resolved configuration (defaults, overridden by `--config FILE`) as TOML.
    Show(ShowArgs),
}

/// Arguments of `config show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// Only this section (e.g. `lidar`, `crowd`).
    pub section: Option<String>,
    /// A TOML file overriding the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Runs a config command.
pub fn run(cmd: ConfigCommand) -> Result<()> {
    match cmd {
        ConfigCommand::Show(args) => {
            let config = Config::resolve(args.config.as_deref())?;
            let value = toml::Value::try_from(&config)?;
            let text = match args.section {
                None => toml::to_string_pretty(&value)?,
                Some(name) => {
                    let Some(section) = value.get(&name) else {
                        let names: Vec<&String> = value.as_table().map(|t| t.keys().collect()).unwrap_or_default();
                        bail!("no configuration section '{name}' (sections: {names:?})");
                    };
                    let mut table = toml::Table::new();
                    table.insert(name, section.clone());
                    toml::to_string_pretty(&table)?
                }
            };
            print!("{text}");
            Ok(())
        }
    }
}
