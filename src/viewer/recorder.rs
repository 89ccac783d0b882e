//! Screenshots and movies from the viewer, made off the UI thread: a recorder thread owns an
//! off-screen renderer ([`Offscreen`], the headless path's) and the MP4 encoder
//! ([`Mp4Writer`]), renders the frames it is sent side by side with the headless overlay, and
//! reports what it wrote. The UI hands frames over without waiting (a full queue drops the
//! frame).

use crate::io::mp4::Mp4Writer;
use crate::io::png::write_png;
use crate::measure::frame::FrameSnapshot;
use crate::render::{Offscreen, SceneStyle};
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};

/// Size of screenshots and movie frames.
pub const RECORD_SIZE: [u32; 2] = [1280, 720];
/// Movie frame rate.
pub const RECORD_FPS: u32 = 30;
/// Movie frames waiting beyond this are dropped.
const MAX_QUEUED_FRAMES: usize = 3;

/// A job for the recorder thread.
pub enum Job {
    /// Render `frames` to a PNG.
    Screenshot(PathBuf, Vec<Arc<FrameSnapshot>>, SceneStyle),
    /// Start a movie.
    StartMovie(PathBuf),
    /// Add a movie frame.
    MovieFrame(Vec<Arc<FrameSnapshot>>, SceneStyle),
    /// Close the movie.
    StopMovie,
}

/// The UI's end of the recorder thread.
pub struct Recorder {
    tx: Sender<Job>,
    rx: Receiver<String>,
    movie: Option<PathBuf>,
    queued: Arc<AtomicUsize>,
}

impl Recorder {
    /// Start the thread (the GPU device is opened on the first job).
    pub fn spawn(repaint: impl Fn() + Send + 'static) -> Result<Recorder> {
        let (tx, jobs) = mpsc::channel::<Job>();
        let (report, rx) = mpsc::channel();
        let queued = Arc::new(AtomicUsize::new(0));
        let in_thread = Arc::clone(&queued);
        std::thread::Builder::new()
            .name("arrest-recorder".into())
            .spawn(move || {
                let mut state = RecorderThread { offscreen: None, movie: None };
                for job in jobs {
                    if matches!(job, Job::MovieFrame(..)) {
                        in_thread.fetch_sub(1, Ordering::Relaxed);
                    }
                    let msg = match state.handle(job) {
                        Ok(Some(m)) => m,
                        Ok(None) => continue,
                        Err(e) => format!("error: {e:#}"),
                    };
                    if report.send(msg).is_err() {
                        break;
                    }
                    repaint();
                }
                if let Some(m) = state.movie.take() {
                    let _ = m.finish();
                }
            })
            .context("starting the recorder thread")?;
        Ok(Recorder { tx, rx, movie: None, queued })
    }

    /// Render a screenshot of `frames` to `path` (reported when written).
    pub fn screenshot(&self, path: PathBuf, frames: Vec<Arc<FrameSnapshot>>, style: SceneStyle) {
        let _ = self.tx.send(Job::Screenshot(path, frames, style));
    }

    /// Start recording a movie.
    pub fn start_movie(&mut self, path: PathBuf) {
        if self.tx.send(Job::StartMovie(path.clone())).is_ok() {
            self.movie = Some(path);
        }
    }

    /// Stop the movie.
    pub fn stop_movie(&mut self) {
        if self.movie.take().is_some() {
            let _ = self.tx.send(Job::StopMovie);
        }
    }

    /// The movie being recorded.
    pub fn movie(&self) -> Option<&PathBuf> {
        self.movie.as_ref()
    }

    /// Offer a movie frame (dropped if the encoder is behind).
    pub fn movie_frame(&self, frames: Vec<Arc<FrameSnapshot>>, style: SceneStyle) {
        if self.movie.is_some() && self.queued.load(Ordering::Relaxed) < MAX_QUEUED_FRAMES {
            self.queued.fetch_add(1, Ordering::Relaxed);
            if self.tx.send(Job::MovieFrame(frames, style)).is_err() {
                self.queued.fetch_sub(1, Ordering::Relaxed);
            }
        }
    }

    /// Messages from the thread since the last call.
    pub fn messages(&self) -> Vec<String> {
        let mut out = Vec::new();
        while let Ok(m) = self.rx.try_recv() {
            out.push(m);
        }
        out
    }
}

struct RecorderThread {
    offscreen: Option<Offscreen>,
    movie: Option<Mp4Writer>,
}

impl RecorderThread {
    fn render(
        &mut self,
        frames: &[Arc<FrameSnapshot>],
        style: SceneStyle,
    ) -> Result<(&[u8], [u32; 2])> {
        if self.offscreen.is_none() {
            self.offscreen = Some(Offscreen::new(RECORD_SIZE)?);
        }
        let r = self.offscreen.as_mut().context("no off-screen renderer")?;
        let scenes: Vec<_> = frames.iter().map(|f| (f.as_ref(), style)).collect();
        let size = r.size();
        Ok((r.render(&scenes)?, size))
    }

    fn handle(&mut self, job: Job) -> Result<Option<String>> {
        match job {
            Job::Screenshot(path, frames, style) => {
                let (pixels, size) = self.render(&frames, style)?;
                write_png(&path, pixels, size)?;
                Ok(Some(format!("wrote {}", path.display())))
            }
            Job::StartMovie(path) => {
                crate::io::mp4::check_encoder()?;
                self.movie = Some(Mp4Writer::start(&path, RECORD_SIZE, RECORD_FPS)?);
                Ok(Some(format!("recording {}", path.display())))
            }
            Job::MovieFrame(frames, style) => {
                if self.movie.is_none() {
                    return Ok(None);
                }
                let (pixels, _) = self.render(&frames, style)?;
                let pixels = pixels.to_vec();
                if let Some(m) = &mut self.movie {
                    m.write_frame(&pixels)?;
                }
                Ok(None)
            }
            Job::StopMovie => match self.movie.take() {
                Some(m) => {
                    let frames = m.frames();
                    let path = m.finish()?;
                    Ok(Some(format!("wrote {} ({frames} frames)", path.display())))
                }
                None => Ok(None),
            },
        }
    }
}
