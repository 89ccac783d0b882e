//! Progress on stderr: an indicatif bar on a terminal, and when stderr is a file or a pipe (a
//! batch job, `nohup`, CI) a plain line every few seconds — phase, percentage, the bar's message
//! and an ETA — so that a run is never silent for minutes. `--quiet` shows neither.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Seconds between plain progress lines.
pub const PLAIN_INTERVAL: Duration = Duration::from_secs(5);

#[derive(Debug)]
struct PlainState {
    label: String,
    len: u64,
    pos: u64,
    message: String,
    started: Instant,
}

impl PlainState {
    fn line(&self) -> String {
        let fraction = if self.len > 0 { self.pos as f64 / self.len as f64 } else { 0.0 };
        let elapsed = self.started.elapsed().as_secs_f64();
        let eta = if fraction > 0.0 && fraction < 1.0 {
            format!(", ETA {:.0} s", elapsed * (1.0 - fraction) / fraction)
        } else {
            String::new()
        };
        format!("{}: {:.0}% {} ({:.0} s{eta})", self.label, 100.0 * fraction, self.message, elapsed)
    }
}

/// A plain reporter: a thread that prints the latest state every [`PLAIN_INTERVAL`].
struct Plain {
    state: Arc<Mutex<PlainState>>,
    stop: Arc<AtomicBool>,
    ticker: Option<std::thread::JoinHandle<()>>,
}

/// A progress display (see the module doc).
pub struct Progress {
    bar: ProgressBar,
    plain: Option<Plain>,
}

impl Progress {
    /// A display of `len` steps labelled `label`, with an indicatif `template` for terminals.
    pub fn new(quiet: bool, len: u64, label: &str, template: &str) -> Progress {
        if quiet {
            return Progress { bar: ProgressBar::hidden(), plain: None };
        }
        if !std::io::stderr().is_terminal() {
            let state = Arc::new(Mutex::new(PlainState {
                label: label.to_string(),
                len,
                pos: 0,
                message: String::new(),
                started: Instant::now(),
            }));
            let stop = Arc::new(AtomicBool::new(false));
            let (s, halt) = (state.clone(), stop.clone());
            let ticker = std::thread::spawn(move || {
                let tick = Duration::from_millis(100);
                let mut last = Instant::now();
                while !halt.load(Ordering::Relaxed) {
                    std::thread::sleep(tick);
                    if last.elapsed() >= PLAIN_INTERVAL {
                        if let Ok(st) = s.lock() {
                            eprintln!("{}", st.line());
                        }
                        last = Instant::now();
                    }
                }
            });
            return Progress {
                bar: ProgressBar::hidden(),
                plain: Some(Plain { state, stop, ticker: Some(ticker) }),
            };
        }
        let bar = ProgressBar::new(len);
        let style = ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        Progress { bar, plain: None }
    }

    fn with_plain(&self, f: impl FnOnce(&mut PlainState)) {
        if let Some(p) = &self.plain
            && let Ok(mut st) = p.state.lock()
        {
            f(&mut st);
        }
    }

    /// Set the position (of `len`).
    pub fn set_position(&self, pos: u64) {
        self.bar.set_position(pos);
        self.with_plain(|st| st.pos = pos);
    }

    /// Set the message shown after the percentage. The first message of a plain display is
    /// printed at once, so that a run says what it is doing from its start.
    pub fn set_message(&self, message: impl Into<String>) {
        let message = message.into();
        self.bar.set_message(message.clone());
        self.with_plain(|st| {
            let first = st.message.is_empty();
            st.message = message;
            if first {
                eprintln!("{}", st.line());
            }
        });
    }

    /// The work is done: show 100 % and end the display.
    pub fn complete(&mut self) {
        self.with_plain(|st| st.pos = st.len);
        self.finish_and_clear();
    }

    /// End the display (also when the work stopped early); a plain one prints its last state.
    pub fn finish_and_clear(&mut self) {
        self.bar.finish_and_clear();
        if let Some(mut p) = self.plain.take() {
            p.stop.store(true, Ordering::Relaxed);
            if let Some(t) = p.ticker.take() {
                let _ = t.join();
            }
            if let Ok(st) = p.state.lock() {
                eprintln!("{}", st.line());
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(p) = &self.plain {
            p.stop.store(true, Ordering::Relaxed);
        }
    }
}
