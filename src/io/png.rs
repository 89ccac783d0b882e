//! PNG frames (image crate): numbered files `frame_000000.png`, … in a directory.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Write RGBA8 pixels (rows top to bottom) as a PNG.
pub fn write_png(path: &Path, rgba: &[u8], size: [u32; 2]) -> Result<()> {
    image::save_buffer(path, rgba, size[0], size[1], image::ExtendedColorType::Rgba8)
        .with_context(|| format!("writing {}", path.display()))
}

/// Read a PNG as RGBA8 pixels and its size.
pub fn read_png(path: &Path) -> Result<(Vec<u8>, [u32; 2])> {
    let img = image::open(path).with_context(|| format!("reading {}", path.display()))?.to_rgba8();
    let size = [img.width(), img.height()];
    Ok((img.into_raw(), size))
}

/// A directory of numbered frames.
#[derive(Debug)]
pub struct PngSequence {
    dir: PathBuf,
    next: u64,
}

impl PngSequence {
    /// Create the directory (it may exist; existing frames are overwritten).
    pub fn create(dir: &Path) -> Result<PngSequence> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(PngSequence { dir: dir.to_path_buf(), next: 0 })
    }

    /// Write the next frame; returns its path.
    pub fn write(&mut self, rgba: &[u8], size: [u32; 2]) -> Result<PathBuf> {
        let path = self.dir.join(format!("frame_{:06}.png", self.next));
        write_png(&path, rgba, size)?;
        self.next += 1;
        Ok(path)
    }

    /// Frames written.
    pub fn count(&self) -> u64 {
        self.next
    }
}
