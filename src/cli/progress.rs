//! Progress of the long commands (run, eval, sweep, reproduce, check), on stderr.
//!
//! On a terminal, an indicatif bar that redraws in place. Anywhere else (a CI log, a Slurm
//! output file, a pipe) a bar draws nothing until the end, so a plain line is written
//! instead each time another tenth of the work is done, and at least every
//! [`PLAIN_EVERY`] even when nothing was reported meanwhile (a heartbeat thread: one long
//! job must not leave a log silent, as if the command hung), and a last line when the work
//! ends: `reproduce: 25/50 (50 %), 31 s`.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::{IsTerminal as _, Write as _};
use std::sync::mpsc::{RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Longest pause between two plain lines while work is reported.
pub(crate) const PLAIN_EVERY: Duration = Duration::from_secs(10);

/// A progress report of `len` steps; [`Progress::set`] and [`Progress::inc`] may be called
/// from any thread.
pub(crate) struct Progress {
    what: Arc<str>,
    started: Instant,
    shape: Shape,
    /// The plain lines' heartbeat: dropping the sender stops it.
    heartbeat: Mutex<Option<(Sender<()>, JoinHandle<()>)>>,
}

enum Shape {
    Bar(ProgressBar),
    Plain(Arc<Mutex<Plain>>),
}

struct Plain {
    len: u64,
    pos: u64,
    message: String,
    /// Tenths of the work already reported.
    tenths: u64,
    last_line: Instant,
    last_pos: Option<u64>,
    /// Lines written so far.
    lines: u64,
}

impl Progress {
    /// A bar on a terminal, plain lines otherwise.
    pub(crate) fn new(len: u64, what: &str) -> Self {
        let terminal = std::io::stderr().is_terminal();
        Progress::with_terminal(len, what, terminal)
    }

    fn with_terminal(len: u64, what: &str, terminal: bool) -> Self {
        Progress::with_heartbeat(len, what, terminal, PLAIN_EVERY)
    }

    fn with_heartbeat(len: u64, what: &str, terminal: bool, every: Duration) -> Self {
        let shape = if terminal {
            let bar = ProgressBar::new(len);
            bar.set_style(
                ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
                    .expect("static template")
                    .progress_chars("=> "),
            );
            bar.set_prefix(what.to_string());
            Shape::Bar(bar)
        } else {
            let now = Instant::now();
            Shape::Plain(Arc::new(Mutex::new(Plain {
                len,
                pos: 0,
                message: String::new(),
                tenths: 0,
                last_line: now,
                last_pos: None,
                lines: 0,
            })))
        };
        let what: Arc<str> = what.into();
        let started = Instant::now();
        let heartbeat = match &shape {
            Shape::Bar(_) => None,
            Shape::Plain(plain) => {
                let (stop, wait) = std::sync::mpsc::channel::<()>();
                let (plain, what) = (Arc::clone(plain), Arc::clone(&what));
                let beat = std::thread::spawn(move || {
                    while let Err(RecvTimeoutError::Timeout) = wait.recv_timeout(every / 4) {
                        let mut p = plain.lock().unwrap_or_else(|e| e.into_inner());
                        if p.last_line.elapsed() >= every {
                            line(&what, started, &mut p);
                        }
                    }
                });
                Some((stop, beat))
            }
        };
        Progress { what, started, shape, heartbeat: Mutex::new(heartbeat) }
    }

    /// Stop the heartbeat, if any, and wait for it.
    fn stop_heartbeat(&self) {
        let beat = self.heartbeat.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some((stop, beat)) = beat {
            drop(stop);
            let _ = beat.join();
        }
    }

    /// `pos` of `len` steps done (`len` may change, as a reproduction learns its size).
    pub(crate) fn set(&self, pos: u64, len: u64) {
        match &self.shape {
            Shape::Bar(bar) => {
                bar.set_length(len);
                bar.set_position(pos);
            }
            Shape::Plain(plain) => {
                let mut p = plain.lock().unwrap_or_else(|e| e.into_inner());
                p.len = len;
                p.pos = pos;
                self.maybe_line(&mut p, false);
            }
        }
    }

    /// `pos` steps done, with a short note (e.g. the success count so far).
    pub(crate) fn set_with(&self, pos: u64, message: String) {
        match &self.shape {
            Shape::Bar(bar) => {
                bar.set_position(pos);
                bar.set_message(message);
            }
            Shape::Plain(plain) => {
                let mut p = plain.lock().unwrap_or_else(|e| e.into_inner());
                p.pos = pos;
                p.message = message;
                self.maybe_line(&mut p, false);
            }
        }
    }

    /// One more step done.
    pub(crate) fn inc(&self) {
        match &self.shape {
            Shape::Bar(bar) => bar.inc(1),
            Shape::Plain(plain) => {
                let mut p = plain.lock().unwrap_or_else(|e| e.into_inner());
                p.pos += 1;
                self.maybe_line(&mut p, false);
            }
        }
    }

    /// The work is over: the bar is cleared, or the last plain line written if the last
    /// one written was not of this position.
    pub(crate) fn finish(&self) {
        self.stop_heartbeat();
        match &self.shape {
            Shape::Bar(bar) => bar.finish_and_clear(),
            Shape::Plain(plain) => {
                let mut p = plain.lock().unwrap_or_else(|e| e.into_inner());
                self.maybe_line(&mut p, true);
            }
        }
    }

    fn maybe_line(&self, p: &mut Plain, last: bool) {
        let tenths = (p.pos.min(p.len) * 10).checked_div(p.len).unwrap_or(0);
        let due = tenths > p.tenths || p.last_line.elapsed() >= PLAIN_EVERY;
        if p.last_pos == Some(p.pos) || !(due || last) {
            return;
        }
        p.tenths = p.tenths.max(tenths);
        line(&self.what, self.started, p);
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.stop_heartbeat();
    }
}

/// Write the plain line of `p` now: `what: pos/len (percent %), note, seconds`.
fn line(what: &str, started: Instant, p: &mut Plain) {
    p.last_line = Instant::now();
    p.last_pos = Some(p.pos);
    p.lines += 1;
    let percent = (100 * p.pos.min(p.len)).checked_div(p.len).unwrap_or(100);
    let note = if p.message.is_empty() { String::new() } else { format!(", {}", p.message) };
    // Progress is a courtesy: a log that cannot be written must not stop the work.
    let _ = writeln!(
        std::io::stderr().lock(),
        "{what}: {}/{} ({percent} %){note}, {:.0} s",
        p.pos,
        p.len,
        started.elapsed().as_secs_f64()
    );
}

/// Run `work`, a run or an evaluation of `len` episodes, under a progress report named
/// `what` that says the successes so far.
pub(crate) fn episodes<T>(
    len: usize,
    what: &str,
    work: impl FnOnce(&mut dyn FnMut(usize, usize)) -> T,
) -> T {
    let bar = Progress::new(len as u64, what);
    let outcome = work(&mut |done, ok| bar.set_with(done as u64, format!("success {ok}/{done}")));
    bar.finish();
    outcome
}

/// The progress of a library workflow of several stages: one [`Progress`] per stage, the
/// previous one finished when the next begins.
pub(crate) struct Stages {
    current: Mutex<Option<Progress>>,
}

impl Stages {
    pub(crate) fn new() -> Self {
        Stages { current: Mutex::new(None) }
    }

    /// Finish the stage under way, if any.
    pub(crate) fn finish(&self) {
        let mut current = self.current.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(bar) = current.take() {
            bar.finish();
        }
    }
}

impl pegrl::workflow::Stages for Stages {
    fn stage(&self, name: &'static str, total: usize) {
        self.finish();
        *self.current.lock().unwrap_or_else(|e| e.into_inner()) =
            Some(Progress::new(total as u64, name));
    }

    fn advance(&self, done: usize, total: usize) {
        if let Some(bar) = self.current.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            bar.set(done as u64, total as u64);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_come_once_per_tenth_and_once_at_the_end() {
        let progress = Progress::with_terminal(40, "t", false);
        let Shape::Plain(plain) = &progress.shape else { panic!("plain expected") };
        let mut reported = Vec::new();
        for _ in 0..40 {
            progress.inc();
            let p = plain.lock().unwrap();
            if p.last_pos == Some(p.pos) && reported.last() != Some(&p.pos) {
                reported.push(p.pos);
            }
        }
        assert_eq!(reported, vec![4, 8, 12, 16, 20, 24, 28, 32, 36, 40]);
        progress.finish();
        assert_eq!(plain.lock().unwrap().last_pos, Some(40), "no second line at the end");
    }

    #[test]
    fn a_silent_stretch_of_work_still_gets_a_line_every_interval() {
        // No update at all: a long first job. The test waits for the lines instead of
        // counting them after a fixed sleep, so a slow or loaded machine only makes it wait
        // longer; what it asserts (lines keep coming, never faster than one an interval, none
        // after finish) no machine's speed can break.
        let every = Duration::from_millis(40);
        let started = Instant::now();
        let progress = Progress::with_heartbeat(10, "t", false, every);
        let Shape::Plain(plain) = &progress.shape else { panic!("plain expected") };
        while plain.lock().unwrap().lines < 3 {
            std::thread::sleep(every / 4);
        }
        let lines = plain.lock().unwrap().lines;
        let intervals = started.elapsed().as_secs_f64() / every.as_secs_f64();
        assert!(lines as f64 <= intervals, "{lines} heartbeat lines in {intervals:.1} intervals");
        progress.finish();
        let after = plain.lock().unwrap().lines;
        std::thread::sleep(every * 3);
        assert_eq!(plain.lock().unwrap().lines, after, "no line after finish");
    }
}
