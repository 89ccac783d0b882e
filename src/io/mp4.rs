//! MP4 movies (H.264, yuv420p) through the `ffmpeg` command line: raw RGBA frames are streamed to
//! its stdin one by one, so no frame store is kept in memory. The movie is written under a
//! temporary name and renamed when the encoder has finished, so a killed run never leaves a
//! truncated file under the final name.
//!
//! Frames go to ffmpeg from a feeder thread through a two-frame queue (buffers are recycled, so
//! nothing is allocated per frame after the first three): rendering the next frame overlaps
//! encoding this one.

use anyhow::{Context, Result, anyhow, bail};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, SyncSender, channel, sync_channel};
use std::thread::JoinHandle;

/// Frames queued between the renderer and the encoder.
const QUEUE_FRAMES: usize = 2;

/// Check that an H.264-capable ffmpeg is on PATH (before a run starts).
pub fn check_encoder() -> Result<()> {
    let out = Command::new("ffmpeg").args(["-hide_banner", "-encoders"]).output();
    match out {
        Err(_) => bail!(
            "--mp4 needs ffmpeg on PATH and it was not found; install it (Debian: `sudo apt-get install ffmpeg`) or use --png"
        ),
        Ok(o) if !String::from_utf8_lossy(&o.stdout).contains("libx264") => {
            bail!(
                "the ffmpeg on PATH has no libx264 encoder; install Debian's ffmpeg package or use --png"
            )
        }
        Ok(_) => Ok(()),
    }
}

/// A movie being encoded.
pub struct Mp4Writer {
    child: Child,
    frames_tx: Option<SyncSender<Vec<u8>>>,
    recycled: Receiver<Vec<u8>>,
    feeder: Option<JoinHandle<Result<()>>>,
    path: PathBuf,
    partial: PathBuf,
    size: [u32; 2],
    frames: u64,
}

impl Mp4Writer {
    /// Start ffmpeg for `size` frames at `fps`.
    pub fn start(path: &Path, size: [u32; 2], fps: u32) -> Result<Mp4Writer> {
        check_encoder()?;
        if !size[0].is_multiple_of(2) || !size[1].is_multiple_of(2) {
            bail!("MP4 (yuv420p) needs an even frame size, got {}x{}", size[0], size[1]);
        }
        let name =
            path.file_name().context("--mp4 needs a file name")?.to_string_lossy().to_string();
        let partial = path.with_file_name(format!(".{name}.part.mp4"));
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut child = Command::new("ffmpeg")
            .args([
                "-y",
                "-hide_banner",
                "-loglevel",
                "error",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgba",
            ])
            .args(["-s", &format!("{}x{}", size[0], size[1]), "-r", &fps.to_string(), "-i", "-"])
            .args(["-c:v", "libx264", "-preset", "superfast", "-crf", "20", "-pix_fmt", "yuv420p"])
            .args(["-movflags", "+faststart"])
            .arg(&partial)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .context("starting ffmpeg")?;
        let mut stdin = child.stdin.take().context("ffmpeg has no stdin")?;
        let (frames_tx, frames_rx) = sync_channel::<Vec<u8>>(QUEUE_FRAMES);
        let (recycle_tx, recycled) = channel();
        let feeder = std::thread::Builder::new()
            .name("mp4 feeder".into())
            .spawn(move || -> Result<()> {
                for frame in frames_rx {
                    stdin.write_all(&frame).context("sending a frame to ffmpeg (did it exit?)")?;
                    let _ = recycle_tx.send(frame);
                }
                Ok(())
            })
            .context("starting the encoder thread")?;
        Ok(Mp4Writer {
            child,
            frames_tx: Some(frames_tx),
            recycled,
            feeder: Some(feeder),
            path: path.to_path_buf(),
            partial,
            size,
            frames: 0,
        })
    }

    /// The feeder's error, after it stopped.
    fn feeder_error(&mut self) -> anyhow::Error {
        self.frames_tx = None;
        match self.feeder.take().map(|h| h.join()) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => anyhow!("the encoder thread panicked"),
            _ => anyhow!("the encoder thread stopped"),
        }
    }

    /// Append one RGBA8 frame.
    pub fn write_frame(&mut self, rgba: &[u8]) -> Result<()> {
        let expected = (4 * self.size[0] * self.size[1]) as usize;
        if rgba.len() != expected {
            bail!("frame has {} bytes, expected {expected}", rgba.len());
        }
        let mut buffer = self.recycled.try_recv().unwrap_or_default();
        buffer.clear();
        buffer.extend_from_slice(rgba);
        let sent = self.frames_tx.as_ref().context("the encoder is closed")?.send(buffer);
        if sent.is_err() {
            return Err(self.feeder_error());
        }
        self.frames += 1;
        Ok(())
    }

    /// Frames written.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Close the stream, wait for ffmpeg and move the movie into place.
    pub fn finish(self) -> Result<PathBuf> {
        let Mp4Writer { child, frames_tx, feeder, path, partial, .. } = self;
        drop(frames_tx);
        let fed = match feeder.map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(anyhow!("the encoder thread panicked")),
            None => Ok(()),
        };
        let out = child.wait_with_output()?;
        fed?;
        if !out.status.success() {
            bail!("ffmpeg failed: {}", String::from_utf8_lossy(&out.stderr).trim());
        }
        std::fs::rename(&partial, &path)
            .with_context(|| format!("moving the movie to {}", path.display()))?;
        Ok(path)
    }
}
