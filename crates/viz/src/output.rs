//! PNG and animated GIF files, written atomically (temporary name, then rename).

use crate::canvas::Canvas;
use std::path::{Path, PathBuf};

/// Why a picture cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// File system error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
    /// Encoder error.
    #[error("{path}: cannot encode: {reason}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's message.
        reason: String,
    },
    /// Frames of a GIF differ in size or there is none.
    #[error("{path}: {reason}")]
    Frames {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn tmp_of(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!("{name}.tmp-{}", std::process::id()))
}

fn finish(path: &Path, tmp: &Path, result: Result<(), VizError>) -> Result<(), VizError> {
    match result
        .and_then(|()| std::fs::rename(tmp, path).map_err(|cause| VizError::Io { path: path.to_path_buf(), cause }))
    {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(tmp);
            Err(e)
        }
    }
}

fn create_parent(path: &Path) -> Result<(), VizError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|cause| VizError::Io { path: parent.to_path_buf(), cause })?;
    }
    Ok(())
}

/// Saves a canvas as PNG.
pub fn save_png(path: &Path, canvas: &Canvas) -> Result<(), VizError> {
    create_parent(path)?;
    let tmp = tmp_of(path);
    let result = (|| {
        let enc_err = |e: png::EncodingError| VizError::Encode { path: path.to_path_buf(), reason: e.to_string() };
        let file = std::fs::File::create(&tmp).map_err(|cause| VizError::Io { path: tmp.clone(), cause })?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), canvas.width(), canvas.height());
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut writer = enc.write_header().map_err(enc_err)?;
        writer.write_image_data(&canvas.pixels).map_err(enc_err)?;
        writer.finish().map_err(enc_err)
    })();
    finish(path, &tmp, result)
}

/// Saves frames as a looping animated GIF, `delay_cs` hundredths of a second per frame.
pub fn save_gif(path: &Path, frames: &[Canvas], delay_cs: u16) -> Result<(), VizError> {
    let Some(first) = frames.first() else {
        return Err(VizError::Frames { path: path.to_path_buf(), reason: "no frame to write".into() });
    };
    let (w, h) = (first.width(), first.height());
    if w > u16::MAX as u32 || h > u16::MAX as u32 {
        return Err(VizError::Frames { path: path.to_path_buf(), reason: format!("{w}×{h} is too large for GIF") });
    }
    if let Some(i) = frames.iter().position(|f| f.width() != w || f.height() != h) {
        return Err(VizError::Frames {
            path: path.to_path_buf(),
            reason: format!("frame {i} differs in size from frame 0"),
        });
    }
    create_parent(path)?;
    let tmp = tmp_of(path);
    let result = (|| {
        let enc_err = |e: gif::EncodingError| VizError::Encode { path: path.to_path_buf(), reason: e.to_string() };
        let file = std::fs::File::create(&tmp).map_err(|cause| VizError::Io { path: tmp.clone(), cause })?;
        let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), w as u16, h as u16, &[]).map_err(enc_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(enc_err)?;
        for f in frames {
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &f.pixels, 10);
            frame.delay = delay_cs;
            enc.write_frame(&frame).map_err(enc_err)?;
        }
        Ok(())
    })();
    finish(path, &tmp, result)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{Rgb, View};

    #[test]
    fn png_and_gif_written() {
        let dir = tempfile::tempdir().unwrap();
        let view = View { x_min: 0.0, y_min: 0.0, px_per_m: 10.0, width: 40, height: 30 };
        let mut a = Canvas::new(view, Rgb::WHITE);
        a.disk(2.0, 1.5, 0.5, Rgb::PERSON);
        let p = dir.path().join("a.png");
        save_png(&p, &a).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(&p).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height, info.color_type), (40, 30, png::ColorType::Rgb));
        let at = |x: usize, y: usize| [buf[3 * (y * 40 + x)], buf[3 * (y * 40 + x) + 1], buf[3 * (y * 40 + x) + 2]];
        assert_eq!(at(20, 15), Rgb::PERSON.0);
        assert_eq!(at(0, 0), Rgb::WHITE.0);
        let g = dir.path().join("a.gif");
        save_gif(&g, &[a.clone(), Canvas::new(view, Rgb::BLACK)], 10).unwrap();
        assert!(std::fs::read(&g).unwrap().starts_with(b"GIF89a"));
        let other = Canvas::new(View { width: 10, ..view }, Rgb::WHITE);
        assert!(save_gif(&g, &[a, other], 10).is_err());
        assert!(std::fs::read(&g).unwrap().starts_with(b"GIF89a"), "old file kept");
    }
}
