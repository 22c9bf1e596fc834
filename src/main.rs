//! `feeder` command line. Each subcommand parses its options and calls one library function.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};

/// Belt feeder start-up co-simulation: DEM coal load coupled to a 110 kW drive model.
#[derive(Parser)]
#[command(name = "feeder", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Analytic feeder loads (Bridgestone, Roberts/AS 3774, DIN 22101) and the site back-calculation.
    Calc {
        /// Scenario TOML (default: the built-in CV014 after alteration).
        scenario: Option<PathBuf>,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Use the seed's literal formulas where they are wrong (hs added as metres).
        #[arg(long)]
        seed_literal: bool,
    },
    /// Direct-on-line start of the drive with a given belt load.
    Drive,
    /// Run the DEM feeder model.
    Dem,
    /// Coupled DEM <-> drive start-up prediction (the main job).
    Startup,
    /// Build and check the FMUs.
    Fmu,
    /// Calibrate DEM friction to the site shear force.
    Calibrate,
    /// Compare a recording with the model and name the missing physics.
    Diagnose,
    /// Benchmarks against peer tools.
    Bench,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Calc { .. } => bail!("`feeder calc` is not implemented yet (issue 2)"),
        Command::Drive => bail!("`feeder drive` is not implemented yet (issue 3)"),
        Command::Dem => bail!("`feeder dem` is not implemented yet (issue 5)"),
        Command::Startup => bail!("`feeder startup` is not implemented yet (issue 7)"),
        Command::Fmu => bail!("`feeder fmu` is not implemented yet (issue 6)"),
        Command::Calibrate => bail!("`feeder calibrate` is not implemented yet (issue 5)"),
        Command::Diagnose => bail!("`feeder diagnose` is not implemented yet (issue 8)"),
        Command::Bench => bail!("`feeder bench` is not implemented yet (issue 4)"),
    }
}
