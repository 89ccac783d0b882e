//! The renderer and the outputs, through real files and real clients: golden images on the
//! software adapter (lavapipe), pixel colours at ellipse centres in both colour modes, an MP4
//! checked by ffprobe, and a `.rrd` read back by the official Rerun SDK (`./setup.sh` installs
//! `rerun-sdk==0.36.3` into `.venv`) whose values match `timeseries.csv`.
//!
//! Regenerate the golden images with `ARREST_BLESS=1 cargo test --release --test it outputs::`.
#![cfg(all(feature = "render", feature = "rrd"))]

use arrest::io::png::{read_png, write_png};
use arrest::measure::frame::{FrameInfo, FrameSnapshot, ParticleShape};
use arrest::render::colormap::OrientationMap;
use arrest::render::overlay::{header_text, layout};
use arrest::render::{ColourMode, Offscreen, SceneStyle};
use std::path::{Path, PathBuf};
use std::process::Command;

const SIZE: [u32; 2] = [480, 270];

/// A fixed scene: six mobile ellipses at known places, angles and contact counts, two wall rows.
fn golden_frame() -> FrameSnapshot {
    let mut particles = Vec::new();
    for k in 0..6 {
        let theta = (30.0 * k as f32).to_radians();
        particles.push(ParticleShape {
            x: 1.2 + 1.6 * k as f32,
            y: 1.0 + 1.5 * (k % 2) as f32,
            a: 0.7,
            b: 0.7 / 3.0,
            dir: [theta.cos(), theta.sin()],
            contacts: k as u8,
            wall: false,
        });
    }
    for k in 0..10 {
        for y in [0.0, 4.0] {
            particles.push(ParticleShape {
                x: 0.5 + k as f32,
                y,
                a: 0.5,
                b: 0.5 / 3.0,
                dir: [1.0, 0.0],
                contacts: 0,
                wall: true,
            });
        }
    }
    FrameSnapshot {
        lx: 10.0,
        y_range: [-0.6, 4.6],
        walls: Some([0.0, 4.0]),
        particles,
        forces: None,
        info: FrameInfo { label: "golden".into(), friction: 0.4, ..Default::default() },
    }
}

fn renderer() -> Offscreen {
    Offscreen::new(SIZE)
        .unwrap_or_else(|e| panic!("{e} (./setup.sh installs the software Vulkan driver)"))
}

fn golden_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name)
}

/// Compare with a committed reference: mean absolute difference ≤ 1/255 per channel, and at
/// most 0.5 % of pixels differing by more than 24/255 in any channel (anti-aliased edges may
/// differ slightly between drivers).
fn assert_matches_golden(pixels: &[u8], name: &str) {
    let path = golden_path(name);
    if std::env::var_os("ARREST_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        write_png(&path, pixels, SIZE).unwrap();
    }
    let (reference, size) =
        read_png(&path).unwrap_or_else(|e| panic!("{e:#}; bless with ARREST_BLESS=1"));
    assert_eq!(size, SIZE);
    let mut total = 0u64;
    let mut bad = 0usize;
    for (a, b) in pixels.chunks(4).zip(reference.chunks(4)) {
        let d = (0..3).map(|c| (a[c] as i32 - b[c] as i32).unsigned_abs()).max().unwrap_or(0);
        total += (0..3).map(|c| (a[c] as i32 - b[c] as i32).unsigned_abs() as u64).sum::<u64>();
        if d > 24 {
            bad += 1;
        }
    }
    let n = (SIZE[0] * SIZE[1]) as f64;
    let mean = total as f64 / (3.0 * n);
    assert!(mean <= 1.0, "{name}: mean difference {mean:.3}/255");
    assert!((bad as f64) <= 0.005 * n, "{name}: {bad} pixels differ by more than 24/255");
}

/// The pixel at a world point of the single scene of `frame`.
fn pixel_at(pixels: &[u8], frame: &FrameSnapshot, x: f32, y: f32) -> [u8; 3] {
    let lay = layout([SIZE[0] as f32, SIZE[1] as f32], &[frame]);
    let v = lay.views[0];
    let px = v.x + x / frame.lx * v.w;
    let py = v.y + (1.0 - (y - frame.y_range[0]) / (frame.y_range[1] - frame.y_range[0])) * v.h;
    let i = 4 * (py as usize * SIZE[0] as usize + px as usize);
    [pixels[i], pixels[i + 1], pixels[i + 2]]
}

/// Whether two rectangles overlap in an area (touching edges do not count).
fn overlap(a: egui::Rect, b: egui::Rect) -> bool {
    let i = a.intersect(b);
    i.width() > 0.0 && i.height() > 0.0
}

#[test]
fn overlay_text_never_overlaps_and_stays_in_its_header() {
    // The demo's two scenes with their labels and fidelity note, at the demo's frame size and
    // smaller ones: the title, the number lines and the note are laid out by the same function
    // the renderer paints with, and no two of them overlap, within a header or across.
    let presets = arrest::scene::demo::demo_presets(&[]).unwrap();
    let note = arrest::driver::fidelity_note(&presets[0]);
    assert!(note.is_some(), "the demo is below the paper's settings and says so");
    let ctx = egui::Context::default();
    let mut checked = 0;
    let _ = ctx.run_ui(egui::RawInput::default(), |ui| {
        let painter = ui.ctx().layer_painter(egui::LayerId::background());
        for size in [[1280.0, 720.0], [1920.0, 1080.0], [960.0, 540.0], [640.0, 360.0]] {
            let frames: Vec<FrameSnapshot> = arrest::scene::demo::SCENES
                .iter()
                .map(|(_, label, friction)| {
                    let mut f = golden_frame();
                    f.info = FrameInfo {
                        label: label.to_string(),
                        strain_amplitude: Some(0.316),
                        friction: *friction,
                        viscous_number: Some(0.0123),
                        accumulated_strain: 123.45,
                        nematic_order: 0.812,
                        packing_fraction: 0.823,
                        contact_number: 4.56,
                        mean_angle_deg: -45.3,
                        note: note.clone(),
                    };
                    f
                })
                .collect();
            let refs: Vec<&FrameSnapshot> = frames.iter().collect();
            let lay = layout(size, &refs);
            let mut all = Vec::new();
            for (f, header) in frames.iter().zip(&lay.headers) {
                let text = header_text(&painter, *header, &f.info);
                assert!(text.note.is_some());
                for b in text.boxes() {
                    assert!(
                        header.expand(0.5).contains_rect(b),
                        "{size:?}: text box {b:?} leaves its header {header:?}"
                    );
                    all.push(b);
                }
            }
            for i in 0..all.len() {
                for j in i + 1..all.len() {
                    assert!(
                        !overlap(all[i], all[j]),
                        "{size:?}: {:?} overlaps {:?}",
                        all[i],
                        all[j]
                    );
                }
            }
            checked += 1;
        }
    });
    assert_eq!(checked, 4);
}

#[test]
fn golden_images_and_centre_colours_in_both_colour_modes() {
    let frame = golden_frame();
    let mut r = renderer();
    let map = OrientationMap::new();
    for (mode, name) in
        [(ColourMode::Orientation, "orientation.png"), (ColourMode::Contacts, "contacts.png")]
    {
        let style = SceneStyle { colour: mode, forces: false };
        let pixels = r.render(&[(&frame, style)]).unwrap().to_vec();
        assert_matches_golden(&pixels, name);
        for p in frame.particles.iter().filter(|p| !p.wall) {
            let expect = style.srgb_of(p, &map);
            let got = pixel_at(&pixels, &frame, p.x, p.y);
            for c in 0..3 {
                assert!(
                    (got[c] as i32 - expect[c] as i32).abs() <= 3,
                    "{name}: centre of the ellipse at ({}, {}) is {got:?}, expected {expect:?}",
                    p.x,
                    p.y
                );
            }
        }
        // Distinct particles get distinct colours in either mode.
        let a = pixel_at(&pixels, &frame, frame.particles[0].x, frame.particles[0].y);
        let b = pixel_at(&pixels, &frame, frame.particles[3].x, frame.particles[3].y);
        assert_ne!(a, b, "{name}");
    }
    // Background between particles and a wall particle's neutral grey.
    let pixels = r.render(&[(&frame, SceneStyle::default())]).unwrap().to_vec();
    let wall = frame.particles.iter().find(|p| p.wall).unwrap();
    assert_eq!(pixel_at(&pixels, &frame, wall.x, wall.y), [0x9a, 0x9a, 0x9a]);
    assert_eq!(pixel_at(&pixels, &frame, 5.0, 3.4), [0xfa, 0xfa, 0xfa]);
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("arrest-outputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn run_writes_an_mp4_that_ffprobe_accepts_and_a_recording_the_rerun_sdk_reads() {
    let dir = scratch("run");
    let (out, mp4, rrd, png) =
        (dir.join("run"), dir.join("movie.mp4"), dir.join("run.rrd"), dir.join("frames"));
    let status = Command::new(env!("CARGO_BIN_EXE_arrest"))
        .args(["run", "quick", "--quiet", "--frames-per-cycle", "5", "--size", "320x240"])
        .args(["--out", out.to_str().unwrap(), "--mp4", mp4.to_str().unwrap()])
        .args(["--rrd", rrd.to_str().unwrap(), "--png", png.to_str().unwrap()])
        .args(["--cache", dir.join("cache").to_str().unwrap()])
        .status()
        .unwrap();
    assert!(status.success());
    // Two periods at 5 frames per period, plus the first: 11 frames.
    assert_eq!(std::fs::read_dir(&png).unwrap().count(), 11);
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames"])
        .args([
            "-show_entries",
            "stream=codec_name,width,height,pix_fmt,nb_read_frames",
            "-of",
            "json",
        ])
        .arg(&mp4)
        .output()
        .expect("ffprobe (./setup.sh installs ffmpeg)");
    assert!(probe.status.success());
    let json: serde_json::Value = serde_json::from_slice(&probe.stdout).unwrap();
    let s = &json["streams"][0];
    assert_eq!(s["codec_name"], "h264");
    assert_eq!(s["pix_fmt"], "yuv420p");
    assert_eq!((s["width"].as_u64(), s["height"].as_u64()), (Some(320), Some(240)));
    assert_eq!(s["nb_read_frames"], "11");

    // The official SDK: verify the file, then read the series back.
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin");
    let verify = Command::new(venv.join("rerun"))
        .args(["rrd", "verify"])
        .arg(&rrd)
        .output()
        .expect("the Rerun SDK in .venv (run ./setup.sh)");
    assert!(
        verify.status.success(),
        "rerun rrd verify: {}",
        String::from_utf8_lossy(&verify.stderr)
    );
    let read = Command::new(venv.join("python"))
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/rrd_read.py"))
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let series: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let table = arrest::io::table::read_csv(&out.join("timeseries.csv")).unwrap();
    let col = |name: &str| table.0.iter().position(|h| h == name).unwrap();
    let rows = &table.1;
    for (entity, column) in [
        ("/series/nematic_order", "nematic_order"),
        ("/series/packing_fraction", "packing_fraction"),
        ("/series/contact_number", "contact_number"),
        ("/series/mean_angle_deg", "mean_angle_deg"),
        ("/series/wall_gap", "wall_gap"),
    ] {
        let values = series[entity].as_array().unwrap_or_else(|| panic!("{entity} missing"));
        assert_eq!(values.len(), rows.len(), "{entity}: one value per sample");
        for (v, row) in values.iter().zip(rows) {
            assert_eq!(v[0].as_f64().unwrap(), row[col("step")], "{entity}: steps");
            assert_eq!(
                v[1].as_f64().unwrap(),
                row[col(column)],
                "{entity} at step {}",
                row[col("step")]
            );
        }
    }
    let stress = series["/series/stress_ratio"].as_array().unwrap();
    for (v, row) in stress.iter().zip(rows) {
        // The default reading: τ = −(σ_xy + σ_yx)/2.
        assert_eq!(v[1].as_f64().unwrap(), -0.5 * (row[col("sigma_xy")] + row[col("sigma_yx")]));
    }
    let cycles = arrest::io::table::read_csv(&out.join("cycles.csv")).unwrap();
    let mu = series["/cycles/mu_abs"].as_array().unwrap();
    let k = cycles.0.iter().position(|h| h == "mu_abs").unwrap();
    assert_eq!(mu.len(), cycles.1.len());
    for (v, row) in mu.iter().zip(&cycles.1) {
        assert_eq!(v[1].as_f64().unwrap(), row[k]);
    }
    assert!(series["/cycles/eta_abs"].is_array() && series["/cycles/viscous_number"].is_array());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_missing_encoder_is_an_error_before_the_run_starts() {
    let dir = scratch("noffmpeg");
    let out = Command::new(env!("CARGO_BIN_EXE_arrest"))
        .args(["run", "quick", "--quiet", "--out", dir.join("run").to_str().unwrap()])
        .args(["--mp4", dir.join("m.mp4").to_str().unwrap()])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("ffmpeg"), "{stderr}");
    assert!(!dir.join("run").exists(), "nothing ran");
    std::fs::remove_dir_all(&dir).ok();
}
