//! `btvol`: the command line of btvol. Subcommands `convolve` (volume -> .btv),
//! `render` (isosurfaces -> PNG, CPU or GPU), `mesh` (exact surface -> PLY/OBJ/VTP),
//! `info` and `view` (the interactive viewer, feature `viewer`). Without an input each uses the embedded synthetic bucky 64^3.
//!
//! Errors are one line on stderr, `btvol: error: ...`, with exit status 1 (2 for bad
//! command-line syntax); progress bars go to stderr when it is a terminal.

/// `println!` that never panics: a closed stdout (`btvol info | head`) is ignored.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

mod common;
mod convolve;
mod info;
mod mesh;
mod render;
mod view;

use std::process::ExitCode;

use clap::error::ErrorKind;
use clap::{Parser, Subcommand};

/// Exact isosurfaces of volume data with BT Volumes (cubic Bezier tetrahedra).
#[derive(Parser, Debug)]
#[command(name = "btvol", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    Convolve(convolve::Args),
    Render(render::Args),
    Mesh(mesh::Args),
    Info(info::Args),
    View(view::Args),
}

/// Joins an error's lines into one: clap's usage and tip lines are dropped, its
/// "[possible values: ...]" kept.
fn one_line(msg: &str) -> String {
    msg.lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty()
                && !l.starts_with("Usage:")
                && !l.starts_with("For more information")
                && !l.starts_with("tip:")
        })
        .map(|l| l.strip_prefix("error: ").unwrap_or(l))
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            return match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    let _ = e.print();
                    ExitCode::SUCCESS
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    let _ = e.print();
                    ExitCode::from(2)
                }
                _ => {
                    eprintln!("btvol: error: {}", one_line(&e.render().to_string()));
                    ExitCode::from(2)
                }
            };
        }
    };
    common::catch_interrupts();
    let result = match &cli.cmd {
        Cmd::Convolve(a) => convolve::run(a),
        Cmd::Render(a) => render::run(a),
        Cmd::Mesh(a) => mesh::run(a),
        Cmd::Info(a) => info::run(a),
        Cmd::View(a) => view::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(_) if common::interrupted() => {
            eprintln!("btvol: interrupted");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("btvol: error: {}", one_line(&e.to_string()));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cli_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn errors_become_one_line() {
        assert_eq!(
            one_line("error: invalid value 'x'\n  [possible values: a, b]\n\nFor more information, try '--help'.\n"),
            "invalid value 'x' [possible values: a, b]"
        );
    }
}
