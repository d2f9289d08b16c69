//! Frames to files: animated GIF (one palette for the whole animation), MP4 through ffmpeg
//! where it is installed, and PNG stills.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::process::{Command, Stdio};

use super::frame::Frame;
use super::RenderError;

/// Writes `frames` as a looping GIF at `fps` frames per second (GIF counts delays in
/// hundredths of a second, so the rate is rounded to one of those).
pub fn write_gif(path: &Path, frames: &[Frame], fps: f64) -> Result<(), RenderError> {
    let (w, h) = (frames[0].width as u16, frames[0].height as u16);
    let palette = Palette::of(frames);
    let file = File::create(path).map_err(|e| RenderError::io(path, e))?;
    let gif_error = |e: gif::EncodingError| RenderError::Encode(format!("{}: {e}", path.display()));
    let mut encoder = gif::Encoder::new(BufWriter::new(file), w, h, &palette.colors).map_err(gif_error)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_error)?;
    let delay = (100.0 / fps).round().max(2.0) as u16;
    for frame in frames {
        let mut indexed = gif::Frame::from_indexed_pixels(w, h, palette.indices(frame), None);
        indexed.delay = delay;
        encoder.write_frame(&indexed).map_err(gif_error)?;
    }
    Ok(())
}

/// Whether `ffmpeg` is on the PATH and runs.
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Writes `frames` as an MP4 at `fps` through ffmpeg (H.264 where ffmpeg has it, its default
/// codec otherwise).
pub fn write_mp4(path: &Path, frames: &[Frame], fps: f64) -> Result<(), RenderError> {
    let (w, h) = (frames[0].width, frames[0].height);
    let spawned = Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24"])
        .args(["-s", &format!("{w}x{h}"), "-r", &format!("{fps}"), "-i", "-"])
        .args(["-pix_fmt", "yuv420p", "-movflags", "+faststart"])
        .arg(path)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = spawned.map_err(|e| RenderError::Encode(format!("cannot start ffmpeg: {e}")))?;
    let mut stdin = child.stdin.take().expect("ffmpeg's stdin is piped");
    let written = frames.iter().try_for_each(|f| stdin.write_all(&f.rgb));
    drop(stdin);
    let output = child
        .wait_with_output()
        .map_err(|e| RenderError::Encode(format!("ffmpeg: {e}")))?;
    if !output.status.success() || written.is_err() {
        return Err(RenderError::Encode(format!(
            "ffmpeg could not write {}: {}",
            path.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    Ok(())
}

pub fn write_png(path: &Path, frame: &Frame) -> Result<(), RenderError> {
    let file = File::create(path).map_err(|e| RenderError::io(path, e))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), frame.width as u32, frame.height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut writer| writer.write_image_data(&frame.rgb))
        .map_err(|e| RenderError::Encode(format!("{}: {e}", path.display())))
}

/// 256 colours learnt (NeuQuant) from a sample of the animation's pixels, and a 15-bit
/// lookup table from colour to palette index.
struct Palette {
    colors: Vec<u8>,
    lookup: Vec<u8>,
}

impl Palette {
    fn of(frames: &[Frame]) -> Self {
        const SAMPLED_PIXELS: usize = 1 << 18;
        let pixels: usize = frames.iter().map(|f| f.rgb.len() / 3).sum();
        let stride = pixels.div_ceil(SAMPLED_PIXELS).max(1);
        let rgba: Vec<u8> = frames
            .iter()
            .flat_map(|f| f.rgb.chunks_exact(3))
            .step_by(stride)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        let quantizer = color_quant::NeuQuant::new(10, 256, &rgba);
        let lookup = (0..1usize << 15)
            .map(|c| {
                let channel = |shift: usize| (((c >> shift) & 31) << 3 | 4) as u8;
                quantizer.index_of(&[channel(10), channel(5), channel(0), 255]) as u8
            })
            .collect();
        Self {
            colors: quantizer.color_map_rgb(),
            lookup,
        }
    }

    fn indices(&self, frame: &Frame) -> Vec<u8> {
        frame
            .rgb
            .chunks_exact(3)
            .map(|p| {
                let key = (p[0] as usize >> 3) << 10 | (p[1] as usize >> 3) << 5 | p[2] as usize >> 3;
                self.lookup[key]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gif_holds_every_frame_in_nearly_its_colours() {
        let frames: Vec<Frame> = [[200, 30, 30], [30, 200, 30], [30, 30, 200]]
            .iter()
            .map(|&c| Frame::filled(16, 8, c))
            .collect();
        let dir = crate::scratch::ScratchDir::new("gif-test").unwrap();
        let path = dir.join("frames.gif");
        write_gif(&path, &frames, 25.0).unwrap();
        let mut options = gif::DecodeOptions::new();
        options.set_color_output(gif::ColorOutput::RGBA);
        let mut decoder = options.read_info(File::open(&path).unwrap()).unwrap();
        let mut decoded = Vec::new();
        while let Some(frame) = decoder.read_next_frame().unwrap() {
            assert_eq!(frame.delay, 4, "25 fps is 4 hundredths of a second a frame");
            decoded.push(frame.buffer[..3].to_vec());
        }
        assert_eq!(decoded.len(), 3);
        for (got, frame) in decoded.iter().zip(&frames) {
            let want = &frame.rgb[..3];
            let err = got
                .iter()
                .zip(want)
                .map(|(&a, &b)| (a as i32 - b as i32).abs())
                .max()
                .unwrap();
            assert!(err <= 12, "decoded {got:?}, drawn {want:?}");
        }
    }
}
