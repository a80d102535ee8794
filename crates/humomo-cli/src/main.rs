//! The standalone `humomo` binary: the command line of [`humomo_cli::run`].
//! Subcommands that need the Python package (`plot`, `train`, `eval`) are run
//! by `python3 -m humomo` (or `$HUMOMO_PYTHON -m humomo`) when it is installed.

use std::process::{Command, ExitCode};

use humomo_cli::{run, Host, Outcome};

fn main() -> ExitCode {
    match run(std::env::args_os(), Host::Standalone) {
        Outcome::Exit(code) => ExitCode::from(code),
        Outcome::Python { command, args } => {
            let python = std::env::var("HUMOMO_PYTHON").unwrap_or_else(|_| "python3".into());
            match Command::new(&python).args(["-m", "humomo", &command]).args(&args).status() {
                Ok(s) => ExitCode::from(s.code().map_or(1, |c| c.clamp(0, 255) as u8)),
                Err(e) => {
                    eprintln!(
                        "humomo: error: `humomo {command}` runs in the humomo Python package, and `{python}` \
                         could not be started ({e}); install it (pip install .) or set HUMOMO_PYTHON"
                    );
                    ExitCode::from(2)
                }
            }
        }
    }
}
