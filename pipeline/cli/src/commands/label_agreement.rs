//! `langshape label-agreement`: the build's grasps re-executed in a second setup (on a
//! table, or by a user MJCF gripper) and Cohen's kappa against the build's labels.

use anyhow::Context;
use std::path::PathBuf;
use std::process::ExitCode;

/// The second setup a build's grasps are re-executed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SetupArg {
    /// The object on a table under its lowest point, gravity and lift as in the labels,
    /// instead of the labels' support force (grasps whose open hand or approach would pass
    /// through the table are counted, not executed).
    Table,
    /// The gripper of --gripper-toml closing with its own actuator.
    Gripper,
}

/// The arguments of `langshape label-agreement`.
#[derive(clap::Args)]
pub struct Args {
    /// A finished build (langshape build).
    pub dir: PathBuf,
    /// The second setup.
    #[arg(long, value_enum)]
    pub setup: SetupArg,
    /// With --setup gripper: a TOML file holding a `[grasp_label.user_gripper]` table (the
    /// adapter: mjcf, base_body, close_actuator, ctrl_open, ctrl_closed, finger_bodies,
    /// tcp_offset_m, tcp_quat_wxyz; relative paths resolve against the file).
    #[arg(long, value_name = "TOML")]
    pub gripper_toml: Option<PathBuf>,
    /// Only the first N objects (by id) of each category.
    #[arg(long, value_name = "N")]
    pub per_category: Option<usize>,
    /// Also write the report as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// Runs `langshape label-agreement`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let setup = match (args.setup, &args.gripper_toml) {
        (SetupArg::Table, None) => langshape_downstream::agreement::Setup::Table,
        (SetupArg::Table, Some(_)) => {
            anyhow::bail!("--gripper-toml is for --setup gripper; drop it or change the setup")
        }
        (SetupArg::Gripper, None) => {
            anyhow::bail!(
                "--setup gripper needs --gripper-toml FILE with a [grasp_label.user_gripper] table"
            )
        }
        (SetupArg::Gripper, Some(path)) => langshape_downstream::agreement::Setup::Gripper(
            langshape_downstream::agreement::user_gripper_from_file(path)?,
        ),
    };
    let r = langshape_downstream::agreement::label_agreement(&args.dir, &setup, args.per_category)?;
    langshape_dataset::outln!("{}", langshape_downstream::agreement::format_report(&r));
    if let Some(path) = args.json {
        std::fs::write(&path, serde_json::to_string_pretty(&r)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
