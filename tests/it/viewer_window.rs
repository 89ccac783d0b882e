//! The real viewer window under Xvfb (software Vulkan, lavapipe): `arrest view` with the
//! scripted test hook (`ARREST_VIEW_TEST`) renders ellipses, its step count advances between
//! two frames, a γ0 change shows up in the next snapshot, the screenshot, .rrd and MP4 buttons
//! write their files (the MP4 read back by ffprobe), the hover readout names a particle, and
//! scroll, drag and double click zoom, pan and reset the view. Fails where `xvfb-run` is not
//! installed (`./setup.sh` installs it), unless `ARREST_SKIP_WINDOW_TEST=1` says to skip it.
//! Prints the measured frame rate.
#![cfg(feature = "test-hook")]

use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("arrest-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn have(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Run `arrest view ARGS` under Xvfb with the test hook; the report and the screenshot.
fn scripted_view(name: &str, args: &[&str]) -> Option<(serde_json::Value, Vec<u8>, [u32; 2])> {
    if std::env::var_os("ARREST_SKIP_WINDOW_TEST").is_some_and(|v| v == "1") {
        eprintln!("skipping the window test (ARREST_SKIP_WINDOW_TEST=1)");
        return None;
    }
    assert!(
        have("xvfb-run"),
        "xvfb-run is not installed: run ./setup.sh, or set ARREST_SKIP_WINDOW_TEST=1 to skip"
    );
    let dir = scratch(name);
    let report = dir.join("report.json");
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x800x24"])
        .arg(env!("CARGO_BIN_EXE_arrest"))
        .arg("view")
        .args(args)
        .arg("--cache")
        .arg(dir.join("cache"))
        .env("ARREST_VIEW_TEST", &report)
        .current_dir(&dir)
        .output()
        .expect("xvfb-run runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "arrest view failed ({}):\n{stderr}", out.status);
    let text = std::fs::read_to_string(&report)
        .unwrap_or_else(|e| panic!("no report {}: {e}\n{stderr}", report.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("report is JSON");
    assert!(json.get("timeout").is_none(), "the script timed out: {json}\n{stderr}");
    // The screenshot button (off-screen renderer) and the .rrd recording, in the working
    // directory.
    let shot = dir.join("arrest-view-screenshot-1.png");
    let shot = image::open(&shot).unwrap_or_else(|e| panic!("{}: {e}\n{json}", shot.display()));
    assert_eq!((shot.width(), shot.height()), (1280, 720));
    if cfg!(feature = "rrd") {
        let rrd = dir.join("arrest-view-recording-1.rrd");
        let len = std::fs::metadata(&rrd).map_or(0, |m| m.len());
        assert!(len > 1000, "{} has {len} bytes\n{json}", rrd.display());
    }
    // The "record MP4" button, pressed after the timing and again 60 frames later: an MP4
    // that ffprobe reads, with the frames the recorder says it wrote.
    let movie = dir.join("arrest-view-movie-1.mp4");
    let said = json["messages"]
        .as_array()
        .and_then(|m| m.iter().filter_map(|m| m.as_str()).find(|m| m.contains(".mp4 (")))
        .unwrap_or_else(|| panic!("the recorder never reported the movie\n{json}"))
        .to_string();
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=nb_read_frames,width,height", "-of", "csv=p=0"])
        .arg(&movie)
        .output()
        .expect("ffprobe runs (./setup.sh installs ffmpeg)");
    let text = String::from_utf8_lossy(&probe.stdout).trim().to_string();
    assert!(probe.status.success(), "ffprobe {}: {}", movie.display(), text);
    let fields: Vec<u64> = text.split(',').filter_map(|f| f.trim().parse().ok()).collect();
    assert_eq!(fields.len(), 3, "ffprobe said {text:?}");
    let frames = fields[2];
    assert!(frames >= 2, "the movie has {frames} frames");
    assert!(said.contains(&format!("({frames} frames)")), "{said} vs {frames} frames read");
    // The hover readout: Xvfb's pointer rests at the screen centre, over the left scene.
    let hover = &json["hover"];
    let particle = hover["particle"].as_u64().unwrap_or_else(|| panic!("no hover\n{json}"));
    let angle = hover["angle_deg"].as_f64().expect("hover angle");
    assert!((-90.0..=90.0).contains(&angle), "hover angle {angle}");
    assert!(hover["contacts"].as_u64().is_some_and(|c| c <= 16), "{hover}");
    assert!(particle < 10_000, "{hover}");
    // Scroll, drag and double-click, given to egui as input events on the canvas: the wheel
    // zooms in about the pointer, a drag 80 px to the right moves the view's centre left (the
    // content follows the pointer) and leaves y alone, a double click restores the whole box.
    let f = |k: &str| json[k].as_f64().unwrap_or_else(|| panic!("no {k}\n{json}"));
    let v = |k: &str| -> [f64; 2] {
        let a = json[k].as_array().unwrap_or_else(|| panic!("no {k}\n{json}"));
        [a[0].as_f64().unwrap(), a[1].as_f64().unwrap()]
    };
    assert_eq!(f("zoom_before"), 1.0);
    let zoom = f("zoom_after_scroll");
    assert!(zoom > 1.2 && zoom < 40.0, "zoom after scrolling: {zoom}");
    let (before, after) = (v("pan_before_drag"), v("pan_after_drag"));
    assert!(after[0] < before[0] - 0.1, "drag right: pan {before:?} → {after:?}");
    assert!(
        (after[1] - before[1]).abs() < 1e-6,
        "a horizontal drag moved y: {before:?} → {after:?}"
    );
    assert_eq!(f("zoom_after_double_click"), 1.0);
    assert_eq!(v("pan_after_double_click"), [0.0, 0.0]);
    let png = json["screenshot"].as_str().expect("a screenshot");
    let img = image::open(png).expect("screenshot PNG").to_rgba8();
    let size = [img.width(), img.height()];
    Some((json, img.into_raw(), size))
}

fn check(json: &serde_json::Value, pixels: &[u8], size: [u32; 2]) {
    let first = json["steps_first"].as_array().expect("steps_first");
    let second = json["steps_second"].as_array().expect("steps_second");
    for (a, b) in first.iter().zip(second) {
        let (a, b) = (a.as_u64().unwrap(), b.as_u64().unwrap());
        assert!(b > a, "the step count advances between two frames: {a} → {b}");
    }
    let requested = json["gamma0_requested"].as_f64().expect("gamma0_requested");
    for g in json["gamma0_seen"].as_array().expect("gamma0_seen") {
        assert_eq!(g.as_f64(), Some(requested), "the γ0 change reached the simulation");
    }
    for n in json["snapshots_until_seen"].as_array().expect("snapshots_until_seen") {
        // The next snapshot, or the one after if one was already on its way.
        assert!(n.as_u64().unwrap() <= 2, "γ0 change took {n} snapshots");
    }
    // Ellipses: the orientation colours are saturated; the UI around them is grey.
    let saturated = pixels
        .chunks_exact(4)
        .filter(|p| {
            let (mx, mn) = (p[0].max(p[1]).max(p[2]), p[0].min(p[1]).min(p[2]));
            mx as i32 - mn as i32 > 40
        })
        .count();
    let fraction = saturated as f64 / (size[0] as f64 * size[1] as f64);
    assert!(fraction > 0.03, "only {:.2} % of the window is coloured", 100.0 * fraction);
    eprintln!(
        "window {}x{}: {:.1} % coloured; {:.1} fps (median frame {:.1} ms, cpu {:.1} ms), particles {}",
        size[0],
        size[1],
        100.0 * fraction,
        json["fps_mean"].as_f64().unwrap_or(f64::NAN),
        json["frame_ms_median"].as_f64().unwrap_or(f64::NAN),
        json["cpu_ms_median"].as_f64().unwrap_or(f64::NAN),
        json["particles"],
    );
}

#[test]
fn the_comparison_window_renders_steps_and_takes_a_gamma0_change() {
    // The demo comparison with fewer particles, to prepare in seconds.
    let args = ["--set", "particles.count=60"];
    if let Some((json, pixels, size)) = scripted_view("view-comparison", &args) {
        assert_eq!(json["sims"].as_u64(), Some(2), "two simulations side by side");
        check(&json, &pixels, size);
    }
}

#[test]
fn a_missing_display_is_a_one_line_error_suggesting_headless_commands() {
    let out = Command::new(env!("CARGO_BIN_EXE_arrest"))
        .arg("view")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("arrest runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = stderr.lines().find(|l| l.starts_with("error:")).expect("an error line");
    assert!(line.contains("arrest run") && line.contains("arrest demo"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
