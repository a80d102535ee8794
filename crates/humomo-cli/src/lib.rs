//! The `humomo` command line: one argument parser for every subcommand.
//!
//! The subcommands that need only Rust (`dtw`, `data summary`, `activemocap`,
//! `predict`) run here; the ones that need torch or matplotlib (`plot`,
//! `train`, `eval`) and the full main job (`demo`, when hosted by Python) are
//! passed through, untouched, to the Python package. [`run`] is called by the
//! standalone binary (`src/main.rs`) and by the Python extension
//! (`humomo._core.cli_main`, behind the `humomo` console script), so both
//! faces parse the same way and `humomo --help` lists everything.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};
use serde_json::json;

use humomo_core as core;

mod activemocap;
mod predict;
mod longterm;

#[derive(Parser)]
#[command(
    name = "humomo",
    version,
    about = "humomo: fast human motion analysis and synthesis.",
    after_help = "Subcommands marked (Python) run in the humomo Python package (pip install .): \
                  `humomo <command> --help` shows their options."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// DTW (default) or soft-DTW between two sequences stored as 2-D .npy
    /// arrays of shape (frames, features), float32 or float64. Prints JSON.
    Dtw {
        /// First sequence (.npy, shape (n, d)).
        a: PathBuf,
        /// Second sequence (.npy, shape (m, d)).
        b: PathBuf,
        /// Sakoe-Chiba radius in frames (tslearn's convention).
        #[arg(long)]
        band: Option<usize>,
        /// Also print the optimal warping path.
        #[arg(long)]
        path: bool,
        /// Compute soft-DTW with this gamma (> 0) instead of exact DTW; also
        /// prints the soft-DTW divergence.
        #[arg(long, value_name = "GAMMA")]
        soft: Option<f64>,
    },
    /// Motion datasets.
    #[command(subcommand)]
    Data(DataCmd),
    /// Active motion capture (ActiveMoCap): simulate a drone choosing viewpoints.
    #[command(subcommand)]
    Activemocap(activemocap::ActiveCmd),
    /// Short-term motion prediction with an exported ONNX model (ONNX Runtime from the
    /// Python `onnxruntime` package): past poses .npy -> future poses .npy, mm.
    Predict(predict::PredictArgs),
    /// Long-term prediction with keyposes (thesis chapter 5): sample many 5-second futures of
    /// a past .npy with an exported keypose model -> futures .npy, mm.
    Longterm(longterm::LongtermArgs),
    /// The main job on built-in synthetic motions, no download: DTW kernels, a drone
    /// choosing its viewpoints, and the committed prediction models. (Python; the
    /// standalone binary runs the kernel table only.)
    #[command(disable_help_flag = true)]
    Demo(PassThrough),
    /// Pictures of real data: skeleton animations, keyposes, cluster centres, BVH files.
    /// (Python; needs humomo[viz])
    #[command(disable_help_flag = true)]
    Plot(PassThrough),
    /// Train a model: `train shortterm ...` (motion prediction), `train feedback ...`
    /// (exercise feedback), `train kp-gru ...` / `train kp-refiner ...` / `train moac ...`
    /// (long-term keyposes).
    /// (Python; needs humomo[torch])
    #[command(disable_help_flag = true)]
    Train(PassThrough),
    /// Evaluate a checkpoint or an exported model: `eval shortterm ...`, `eval feedback ...`,
    /// `eval longterm ...` (the keypose protocol: MOAC, PSKL, diversity, MPJPE). (Python)
    #[command(disable_help_flag = true)]
    Eval(PassThrough),
    /// Exercise feedback for one repetition (REP.npy or a UI-PRMD positions text file): the
    /// movement, the verdict, what to change, the corrected repetition. (Python, no torch)
    #[command(disable_help_flag = true)]
    Feedback(PassThrough),
}

/// The arguments of a subcommand that the Python package parses, untouched.
#[derive(Args)]
struct PassThrough {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
    args: Vec<String>,
}

/// The standalone binary's own `demo`: the kernels on the example motions.
#[derive(Parser)]
#[command(name = "humomo demo", about = "Run the DTW kernels on the built-in synthetic example motions and print a table.")]
struct DemoArgs {
    /// Frames per example motion (25 fps).
    #[arg(long, default_value_t = 100)]
    frames: usize,
}

#[derive(Subcommand)]
enum DataCmd {
    /// Subjects x actions table of a Human3.6M or CMU-Mocap exp-map release (npz or text
    /// files): frame counts, missing sequences, byte-identical copies of test data.
    Summary {
        /// The release: npz file or folder (e.g. ../shared/data/h36m, ../shared/data/cmu).
        path: PathBuf,
    },
}

fn data_summary(path: &Path) -> Result<(), String> {
    let inv = core::dataset::inventory(path).map_err(|e| e.to_string())?;
    // A closed pipe (`| head`) ends the output quietly instead of panicking in println!.
    use std::io::Write;
    match writeln!(std::io::stdout(), "{}\n\n{}", inv.report(), inv.table()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.to_string()),
        _ => Ok(()),
    }
}

/// A 2-D float .npy array as `(values, frames, features)`, read by the checked
/// reader of `humomo_core::npy` (the header is checked against the payload first).
fn read_npy(path: &Path) -> Result<(Vec<f64>, usize, usize), String> {
    let (vals, shape) = core::npy::read_npy(path).map_err(|e| e.to_string())?;
    if shape.len() != 2 {
        return Err(format!(
            "{}: expected a 2-D array of shape (frames, features), got {}-D with shape {shape:?}",
            path.display(),
            shape.len()
        ));
    }
    Ok((vals, shape[0], shape[1]))
}

fn run_dtw(a: &Path, b: &Path, band: Option<usize>, path: bool, soft: Option<f64>) -> Result<serde_json::Value, String> {
    let (da, n, d) = read_npy(a)?;
    let (db, m, e) = read_npy(b)?;
    let name_a = a.display().to_string();
    let name_b = b.display().to_string();
    let x = core::Seq::new(&name_a, &da, n, d).map_err(|e| e.to_string())?;
    let y = core::Seq::new(&name_b, &db, m, e).map_err(|e| e.to_string())?;
    let err = |e: core::Error| format!("{name_a} vs {name_b}: {e}");
    let mut out = json!({ "a": name_a, "b": name_b, "shape_a": [n, d], "shape_b": [m, e] });
    if let Some(gamma) = soft {
        if band.is_some() || path {
            return Err("--soft cannot be combined with --band or --path".into());
        }
        out["gamma"] = json!(gamma);
        out["soft_dtw"] = json!(core::soft_dtw(&x, &y, gamma).map_err(err)?);
        out["soft_dtw_divergence"] = json!(core::soft_dtw_divergence(&x, &y, gamma).map_err(err)?);
        return Ok(out);
    }
    out["band"] = json!(band);
    if path {
        let (cost, p) = core::dtw_path(&x, &y, band).map_err(err)?;
        out["dtw"] = json!(cost);
        out["path"] = json!(p);
    } else {
        out["dtw"] = json!(core::dtw(&x, &y, band).map_err(err)?);
    }
    Ok(out)
}

fn run_demo(frames: usize) -> Result<(), String> {
    let err = |e: core::Error| e.to_string();
    let motions = [("walk", 1.0), ("walk", 1.3), ("squat", 1.0), ("wave", 1.0)];
    // Metres, so that the soft-DTW temperature gamma = 1 m^2 is meaningful.
    let data: Vec<Vec<f64>> = motions
        .iter()
        .map(|&(name, tempo)| core::example_motion(name, frames, 25.0, tempo).map(|v| v.iter().map(|x| x / 1000.0).collect()))
        .collect::<Result<_, _>>()
        .map_err(err)?;
    let label = |k: usize| format!("{}@{:.1}x", motions[k].0, motions[k].1);
    let seq = |k: usize| core::Seq::new("example", &data[k], frames, 45);
    println!("humomo demo: built-in SYNTHETIC example motions (15 joints, {frames} frames at 25 fps, metres)");
    println!(
        "{:<11} {:<11} {:>10} {:>12} {:>10} {:>12} {:>12} {:>10}",
        "a", "b", "dtw [m^2]", "band=10", "path len", "rms [mm]", "soft g=1", "div g=1"
    );
    for (i, j) in [(0, 1), (0, 2), (0, 3), (2, 3)] {
        let (x, y) = (seq(i).map_err(err)?, seq(j).map_err(err)?);
        let (cost, p) = core::dtw_path(&x, &y, None).map_err(err)?;
        // Root-mean-square joint distance along the optimal path.
        let rms = (cost / (p.len() * 15) as f64).sqrt() * 1000.0;
        println!(
            "{:<11} {:<11} {:>10.3} {:>12.3} {:>10} {:>12.1} {:>12.3} {:>10.3}",
            label(i),
            label(j),
            cost,
            core::dtw(&x, &y, Some(10)).map_err(err)?,
            p.len(),
            rms,
            core::soft_dtw(&x, &y, 1.0).map_err(err)?,
            core::soft_dtw_divergence(&x, &y, 1.0).map_err(err)?,
        );
    }
    println!("The same walk at another tempo aligns far more cheaply than a different motion.");
    Ok(())
}

/// Who runs the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Host {
    /// The standalone `humomo` binary: Python subcommands are run by
    /// `python3 -m humomo` (or `$HUMOMO_PYTHON`), if it is there.
    Standalone,
    /// The Python package (`humomo._core.cli_main`): Python subcommands are
    /// handed back to it.
    Python,
}

/// What [`run`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The command ran (or failed) here; the process exit status.
    Exit(u8),
    /// A Python subcommand: `command` and its arguments, for the Python package.
    Python { command: String, args: Vec<String> },
}

/// Parse `argv` (program name first) and run the command. Help, version and
/// usage errors are printed as clap prints them (exit status 0 or 2); errors
/// of a command are printed as `humomo: error: ...` with status 2.
pub fn run<I, T>(argv: I, host: Host) -> Outcome
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(argv) {
        Ok(c) => c,
        Err(e) => {
            // Help and version go to stdout (status 0), usage errors to stderr (2).
            let _ = e.print();
            return Outcome::Exit(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let python = |command: &str, p: PassThrough| Outcome::Python { command: command.into(), args: p.args };
    let res = match cli.cmd {
        Cmd::Dtw { a, b, band, path, soft } => run_dtw(&a, &b, band, path, soft).map(|v| println!("{v}")),
        Cmd::Activemocap(c) => activemocap::run(c),
        Cmd::Predict(a) => predict::run(a),
        Cmd::Longterm(a) => longterm::run(a),
        Cmd::Data(DataCmd::Summary { path }) => data_summary(&path),
        Cmd::Demo(p) if host == Host::Standalone => match DemoArgs::try_parse_from(std::iter::once("humomo demo".to_string()).chain(p.args)) {
            Ok(d) => run_demo(d.frames),
            Err(e) => {
                let _ = e.print();
                return Outcome::Exit(if e.use_stderr() { 2 } else { 0 });
            }
        },
        Cmd::Demo(p) => return python("demo", p),
        Cmd::Plot(p) => return python("plot", p),
        Cmd::Train(p) => return python("train", p),
        Cmd::Eval(p) => return python("eval", p),
        Cmd::Feedback(p) => return python("feedback", p),
    };
    match res {
        Ok(()) => Outcome::Exit(0),
        Err(e) => {
            eprintln!("humomo: error: {e}");
            Outcome::Exit(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn py(command: &str, args: &[&str]) -> Outcome {
        Outcome::Python { command: command.into(), args: args.iter().map(|s| s.to_string()).collect() }
    }

    #[test]
    fn python_subcommands_come_back_untouched() {
        assert_eq!(run(["humomo", "plot", "--help"], Host::Python), py("plot", &["--help"]));
        assert_eq!(run(["humomo", "train", "shortterm", "--epochs", "3"], Host::Python), py("train", &["shortterm", "--epochs", "3"]));
        assert_eq!(run(["humomo", "eval", "-x", "--", "y"], Host::Python), py("eval", &["-x", "--", "y"]));
        assert_eq!(run(["humomo", "demo"], Host::Python), py("demo", &[]));
        // The standalone binary runs its own demo (the kernel table) instead.
        assert_eq!(run(["humomo", "demo", "--frames", "20"], Host::Standalone), Outcome::Exit(0));
        assert_eq!(run(["humomo", "demo", "--frames", "x"], Host::Standalone), Outcome::Exit(2));
    }

    #[test]
    fn usage_and_input_errors_are_exit_status_2() {
        assert_eq!(run(["humomo"], Host::Python), Outcome::Exit(2));
        assert_eq!(run(["humomo", "nope"], Host::Python), Outcome::Exit(2));
        assert_eq!(run(["humomo", "--help"], Host::Python), Outcome::Exit(0));
        assert_eq!(run(["humomo", "dtw", "/nonexistent/a.npy", "/nonexistent/b.npy"], Host::Python), Outcome::Exit(2));
        assert_eq!(run(["humomo", "data", "summary", "/nonexistent"], Host::Python), Outcome::Exit(2));
    }
}
