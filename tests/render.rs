//! `modskill render` draws a trained run's skills with MuJoCo's renderer: a GIF per skill, a
//! gallery of all of them and a still strip, with the robot in the picture and moving between
//! frames; where EGL cannot start it fails, naming the packages to install.

#![cfg(feature = "render")]

use modskill::algo::RunDir;
use modskill::config::Config;
use modskill::robot_training::robot_trainer;
use modskill::scratch::ScratchDir;
use std::fs::File;
use std::path::Path;
use std::process::{Command, Output};

fn trained_run(name: &str) -> ScratchDir {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml");
    let config = Config::from_file(&smoke).unwrap();
    let dir = ScratchDir::new(&format!("render-{name}")).unwrap();
    let mut trainer = robot_trainer(&config).unwrap_or_else(|e| panic!("{e}"));
    trainer.train_iteration().unwrap();
    trainer.policy_snapshot().save(&RunDir::new(&dir).policy()).unwrap();
    dir
}

fn render(run: &Path, envs: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["render", "--seconds", "1", "--run"])
        .arg(run)
        .envs(envs.iter().copied())
        .output()
        .unwrap()
}

/// Every frame of a GIF as RGB, with its size.
fn decode(path: &Path) -> (usize, usize, Vec<Vec<u8>>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(File::open(path).unwrap()).unwrap();
    let (w, h) = (decoder.width() as usize, decoder.height() as usize);
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!((frame.width as usize, frame.height as usize), (w, h), "full frames");
        frames.push(frame.buffer.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect());
    }
    (w, h, frames)
}

fn luminance(p: &[u8]) -> f64 {
    0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
}

#[test]
fn render_draws_the_robot_moving_in_every_skill_and_a_gallery() {
    let run = trained_run("draw");
    let out = render(&run, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && stderr.contains("cannot open an OpenGL context") {
        assert!(
            std::env::var_os("MODSKILL_REQUIRE_RENDER").is_none(),
            "MODSKILL_REQUIRE_RENDER is set but rendering failed: {stderr}"
        );
        eprintln!("skipping: this machine cannot render ({stderr})");
        return;
    }
    assert!(out.status.success(), "{stderr}");
    let dir = run.join("render");
    for k in 0..4 {
        let (w, h, frames) = decode(&dir.join(format!("skill{k}.gif")));
        assert_eq!((w, h), (480, 360));
        // 1 s at 50 policy steps per second, every second step: 25 frames, fewer after a fall.
        assert!((1..=25).contains(&frames.len()), "skill {k}: {} frames", frames.len());
        let first = &frames[0];
        // The camera looks down on the trunk: the robot's dark geoms in the middle of the
        // picture, the light floor and sky around it.
        let centre: Vec<f64> = (h / 3..2 * h / 3)
            .flat_map(|y| (w / 3..2 * w / 3).map(move |x| (x, y)))
            .map(|(x, y)| luminance(&first[3 * (y * w + x)..]))
            .collect();
        let dark = centre.iter().filter(|&&l| l < 110.0).count() as f64 / centre.len() as f64;
        assert!(
            dark > 0.02,
            "skill {k}: no robot in the middle of the frame ({:.3} dark)",
            dark
        );
        let below_label: Vec<f64> = (h - 20..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| luminance(&first[3 * (y * w + x)..]))
            .collect();
        assert!(
            below_label.iter().sum::<f64>() / below_label.len() as f64 > 120.0,
            "skill {k}: the floor is not lit"
        );
        if frames.len() > 1 {
            let last = frames.last().unwrap();
            let changed = first.iter().zip(last).filter(|(a, b)| a != b).count();
            assert!(
                changed > 100,
                "skill {k}: the first and last frames are the same picture"
            );
        }
    }
    let (w, h, frames) = decode(&dir.join("gallery.gif"));
    assert_eq!((w, h), (4 * 160 + 3 * 4, 120), "four 160×120 loops in one row");
    assert!(!frames.is_empty());
    let strip = std::fs::read(dir.join("gallery-strip.png")).unwrap();
    assert!(strip.starts_with(b"\x89PNG"));
}

#[test]
fn without_egl_render_says_which_packages_to_install() {
    let run = trained_run("no-egl");
    // glvnd finds no EGL vendor library, as on a machine without Mesa's EGL.
    let out = render(
        &run,
        &[("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent/egl_vendor.json")],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "rendered without an EGL vendor");
    assert!(
        stderr.contains("libegl-mesa0") && stderr.contains("apt-get install"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
