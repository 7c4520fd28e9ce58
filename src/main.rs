//! The `pegrl` command line: parse, dispatch each command to its file in `cli::commands`,
//! and turn a failure into a message and an exit status (`cli::exit`).

mod cli;

use clap::Parser;
use cli::args::{Cli, Command};
use cli::commands;
use cli::output::tell;
use std::io::IsTerminal as _;
use std::process::ExitCode;

/// Run `command`; its exit status on success.
fn dispatch(command: Command) -> pegrl::error::Result<ExitCode> {
    let done = |r: pegrl::error::Result<()>| r.map(|()| ExitCode::SUCCESS);
    match command {
        Command::Run(args) => done(commands::run::run(args)),
        Command::Eval(args) => done(commands::eval::run(args)),
        Command::Calibrate(args) => done(commands::calibrate::run(args)),
        Command::Sweep(args) => done(commands::sweep::run(args)),
        Command::Reproduce(args) => done(commands::reproduce::run(args)),
        Command::Robustness(args) => done(commands::robustness::run(args)),
        Command::Merge(args) => done(commands::merge::run(args)),
        Command::Compare(args) => done(commands::compare::run(args)),
        Command::Budget(args) => done(commands::budget::run(args)),
        Command::Check(args) => commands::check::run(args),
        Command::Config(args) => done(commands::config::run(args)),
        Command::Animate(args) => done(commands::animate::run(args)),
        Command::Scene(args) => done(commands::scene::run(args)),
    }
}

/// The command line parsed, or the exit status of what clap said instead: its help or
/// version on stdout, written as every other output is (a failed write is an error, exit 1,
/// as `pegrl run … > /dev/full`), or its error on stderr (exit 2).
fn parse() -> Result<Cli, ExitCode> {
    let args = cli::args::attach_negative_values(std::env::args_os());
    let e = match Cli::try_parse_from(args) {
        Ok(cli) => return Ok(cli),
        Err(e) => e,
    };
    if !matches!(
        e.kind(),
        clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
    ) {
        let _ = e.print();
        return Err(ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2)));
    }
    // Styled on a terminal, as clap itself prints it; plain text elsewhere.
    let text = e.render();
    let shown = if std::io::stdout().is_terminal() {
        cli::output::emit(format_args!("{}", text.ansi()))
    } else {
        cli::output::emit(format_args!("{text}"))
    };
    match shown {
        Ok(()) => Err(ExitCode::SUCCESS),
        Err(e) if cli::output::is_closed_pipe(&e) => Err(ExitCode::from(1)),
        Err(e) => {
            tell!("error: {}", cli::exit::message(&e));
            Err(cli::exit::code(&e))
        }
    }
}

fn main() -> ExitCode {
    let cli = match parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    // Only the commands that run work in parallel read the thread count (and
    // SLURM_CPUS_PER_TASK), so that a bad value never stops `config`, `compare` and the
    // other commands, which run on the main thread.
    let parallel = matches!(
        cli.command,
        Command::Sweep(_)
            | Command::Reproduce(_)
            | Command::Robustness(_)
            | Command::Budget(_)
            | Command::Check(_)
    );
    let threads = if parallel {
        cli::threads::configure(cli.threads.map(|n| n as usize)).map(Some)
    } else {
        Ok(None)
    };
    let outcome = threads.and_then(|threads| {
        // A log (stderr not a terminal) says what the allocation gave, as --verbose does;
        // a capped count is said everywhere, since it is not what was asked for.
        if let Some(threads) = threads
            && (cli.verbose || !std::io::stderr().is_terminal() || threads.capped_from.is_some())
        {
            tell!("pegrl: {threads}");
        }
        dispatch(cli.command)
    });
    match outcome {
        Ok(code) => code,
        // The reader of stdout stopped reading: nothing to tell it (see cli::output).
        Err(e) if cli::output::is_closed_pipe(&e) => ExitCode::from(1),
        Err(e) => {
            tell!("error: {}", cli::exit::message(&e));
            cli::exit::code(&e)
        }
    }
}
