//! Run one episode of the constant or the fuzzy controller and write it as an animated GIF
//! of the side view (`pegrl::env::render`), and optionally one frame of it as a PNG.
//!
//! ```text
//! cargo run --release --example animate_episode -- [OUT.gif] [--config FILE] [--seed N]
//!     [--episode K] [--fuzzy] [--delay-ms MS] [--size WxH] [--png FILE --png-step N]
//! ```
//!
//! The episode is episode K (from 0, default 0) of the run with run seed N (default 1), as
//! `pegrl run constant --seed N` (or `fuzzy`) steps it as episode K + 1: the same
//! configuration (the experiment's defaults, or `--config` laid over them), start pose and
//! actions. The README's frame is
//! `animate_episode target/episode.gif --png docs/figures/side_view.png --png-step 4`.

use pegrl::env::Environment;
use pegrl::env::peg::{PegAction, PegInHole};
use pegrl::env::render::{DEFAULT_SIZE, Frame, SideView};
use pegrl::env::tasks::FuzzyAgent;
use pegrl::error::{Error, Result};
use pegrl::experiment::ExperimentKind;
use pegrl::experiment::config_file;
use pegrl::fuzzy::controller::FuzzyStiffness;
use std::path::PathBuf;
use std::process::ExitCode;

struct Args {
    out: PathBuf,
    config: Option<PathBuf>,
    seed: u64,
    episode: u64,
    fuzzy: bool,
    delay_ms: u32,
    size: (u32, u32),
    png: Option<(PathBuf, usize)>,
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        out: PathBuf::from("episode.gif"),
        config: None,
        seed: 1,
        episode: 0,
        fuzzy: false,
        delay_ms: 120,
        size: DEFAULT_SIZE,
        png: None,
    };
    let mut png_path = None;
    let mut png_step = None;
    let mut it = std::env::args().skip(1);
    let usage = |m: String| Error::Other(m);
    while let Some(arg) = it.next() {
        let mut value =
            |flag: &str| it.next().ok_or_else(|| usage(format!("{flag}: needs a value")));
        match arg.as_str() {
            "--config" => a.config = Some(PathBuf::from(value("--config")?)),
            "--seed" => a.seed = number(&value("--seed")?, "--seed")?,
            "--episode" => a.episode = number(&value("--episode")?, "--episode")?,
            "--fuzzy" => a.fuzzy = true,
            "--delay-ms" => a.delay_ms = number(&value("--delay-ms")?, "--delay-ms")?,
            "--size" => {
                let v = value("--size")?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or_else(|| usage(format!("--size: expected WxH, got {v}")))?;
                a.size = (number(w, "--size")?, number(h, "--size")?);
            }
            "--png" => png_path = Some(PathBuf::from(value("--png")?)),
            "--png-step" => png_step = Some(number(&value("--png-step")?, "--png-step")?),
            s if s.starts_with("--") => return Err(usage(format!("unknown flag {s}"))),
            s => a.out = PathBuf::from(s),
        }
    }
    a.png = match (png_path, png_step) {
        (Some(p), step) => Some((p, step.unwrap_or(0))),
        (None, Some(_)) => return Err(usage("--png-step: needs --png".into())),
        (None, None) => None,
    };
    Ok(a)
}

fn number<T: std::str::FromStr>(s: &str, flag: &str) -> Result<T> {
    s.parse().map_err(|_| Error::Other(format!("{flag}: `{s}` is not a non-negative integer")))
}

fn run(a: &Args) -> Result<()> {
    let kind = if a.fuzzy { ExperimentKind::Fuzzy } else { ExperimentKind::Constant };
    let config = config_file::resolve(Some(kind), a.config.as_deref())?;
    let mut env = PegInHole::new(config.env_config(), a.seed)?;
    let view = SideView::of(&env, a.size)?;
    let mut fuzzy = FuzzyAgent(FuzzyStiffness::new(config.fuzzy.clone()));
    let [k1, k2, k3] = config.constant.stiffness;
    let constant = PegAction::Stiffness { k_xy: k1, k_z: k2, k_rot: k3 };

    let mut obs = env.reset(env.episode_seed(a.episode));
    let mut frames = vec![Frame::capture(&env, None)];
    let outcome = loop {
        let action = if a.fuzzy {
            pegrl::env::Agent::<PegInHole>::act(&mut fuzzy, &obs, false)
        } else {
            constant
        };
        let step = env.step(&action)?;
        frames.push(Frame::capture(&env, Some((&step.info, &action))));
        obs = step.observation;
        if step.terminated || step.truncated {
            break step.info.outcome;
        }
    };
    view.write_gif(&frames, a.delay_ms, &a.out)?;
    let name = outcome.map_or("none", |o| o.as_str());
    println!("{}: {} frames, outcome {name}", a.out.display(), frames.len());
    if let Some((png, step)) = &a.png {
        let frame = frames.get(*step).ok_or_else(|| {
            Error::Other(format!(
                "--png-step: {step} is past the episode's {} frames",
                frames.len()
            ))
        })?;
        view.write_png(frame, png)?;
        println!("{}: frame {step}", png.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    match parse_args().and_then(|a| run(&a)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("animate_episode: {e}");
            ExitCode::FAILURE
        }
    }
}
