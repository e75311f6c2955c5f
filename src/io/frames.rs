//! Frame sources: image files, folders of them (sorted by file name), and video files decoded by
//! the `ffmpeg` program (piped as a stream of binary PGM images, or PPM for a family that reads
//! colour, so no library is linked). Frames come in the form a [`FrameFormat`] asks for.
//!
//! Frames are read one at a time, so memory stays flat however long the input. A frame that
//! cannot be read is yielded as an error and the stream goes on.

use std::ffi::OsStr;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::{Arc, Mutex};

pub use crate::image::FrameFormat;
use crate::image::{load_frame, Frame as Pixels, GrayImage, Image, RgbImage};

/// Extensions read as still images.
pub const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "pgm", "ppm", "pnm"];
/// Extensions read as video through ffmpeg.
pub const VIDEO_EXTENSIONS: [&str; 9] = [
    "mp4", "mkv", "avi", "mov", "webm", "m4v", "mpg", "ts", "h264",
];

/// The environment variable that names the ffmpeg program (default `ffmpeg` on the PATH).
pub const FFMPEG_ENV: &str = "TOUCHDOWN_FFMPEG";

/// Errors from frame sources.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// A file or folder could not be read.
    #[error("cannot read {path}: {message}")]
    Read {
        /// The path.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// ffmpeg is not installed.
    #[error("reading video {path} needs the ffmpeg program, which was not found (install it, e.g. `apt-get install ffmpeg`, or set {FFMPEG_ENV})")]
    FfmpegMissing {
        /// The video.
        path: PathBuf,
    },
    /// ffmpeg failed or sent a malformed stream.
    #[error("decoding video {path} failed: {message}")]
    Video {
        /// The video.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// One input item after expanding folders.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InputItem {
    /// A still image.
    Image(PathBuf),
    /// A video file.
    Video(PathBuf),
    /// A path that could not be listed or classified; becomes one error frame.
    Unreadable(PathBuf, String),
}

fn has_ext(path: &Path, exts: &[&str]) -> bool {
    path.extension()
        .and_then(OsStr::to_str)
        .is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// Expands inputs: folders become their image files sorted by file name; video extensions
/// become videos; anything else is treated as an image (its decoder will say if it is not).
pub fn expand_inputs(inputs: &[PathBuf]) -> Vec<InputItem> {
    let mut items = Vec::new();
    for input in inputs {
        if input.is_dir() {
            match std::fs::read_dir(input) {
                Ok(entries) => {
                    let mut files: Vec<PathBuf> = entries
                        .filter_map(|e| e.ok().map(|e| e.path()))
                        .filter(|p| p.is_file() && has_ext(p, &IMAGE_EXTENSIONS))
                        .collect();
                    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
                    if files.is_empty() {
                        items.push(InputItem::Unreadable(
                            input.clone(),
                            "folder holds no PNG, JPEG or PGM images".into(),
                        ));
                    }
                    items.extend(files.into_iter().map(InputItem::Image));
                }
                Err(e) => items.push(InputItem::Unreadable(input.clone(), e.to_string())),
            }
        } else if has_ext(input, &VIDEO_EXTENSIONS) || is_v4l2_device(input) {
            items.push(InputItem::Video(input.clone()));
        } else {
            items.push(InputItem::Image(input.clone()));
        }
    }
    items
}

/// One frame from a source.
#[derive(Debug)]
pub struct Frame {
    /// 0-based index over all inputs.
    pub index: usize,
    /// File name, or `video.mp4#N` for the N-th frame of a video.
    pub source: String,
    /// The frame, or why it could not be read.
    pub image: Result<Pixels, FrameError>,
}

/// Loads a still image as gray (see [`crate::image::load_gray`]), its error as a frame error.
pub fn load_frame_gray(path: &Path) -> Result<GrayImage, FrameError> {
    match load_frame_as(path, FrameFormat::default())? {
        Pixels::Gray(g) => Ok(g),
        _ => unreachable!("the default format is gray"),
    }
}

/// Loads a still image in the form `format` asks for ([`load_frame`]), its error as a frame
/// error.
pub fn load_frame_as(path: &Path, format: FrameFormat) -> Result<Pixels, FrameError> {
    load_frame(path, format).map_err(|e| FrameError::Read {
        path: path.to_owned(),
        message: match e {
            crate::image::ImageIoError::Read { source, .. }
            | crate::image::ImageIoError::Write { source, .. } => source.to_string(),
            crate::image::ImageIoError::TooLarge {
                width,
                height,
                max_width,
                max_height,
                ..
            } => format!(
                "it is {width}×{height}, bigger than the camera's {max_width}×{max_height}: not decoded"
            ),
        },
    })
}

/// Reads one binary PGM (P5, 8-bit) image from a stream; `Ok(None)` at a clean end of stream.
pub fn read_pgm<R: BufRead>(r: &mut R) -> Result<Option<GrayImage>, String> {
    match read_pnm(r)? {
        None => Ok(None),
        Some(Pixels::Gray(g)) => Ok(Some(g)),
        Some(_) => Err("expected a P5 image, got 'P6'".into()),
    }
}

/// Reads one binary PGM (P5) or PPM (P6) 8-bit image from a stream, as a gray or an RGB
/// frame; `Ok(None)` at a clean end of stream.
pub fn read_pnm<R: BufRead>(r: &mut R) -> Result<Option<Pixels>, String> {
    if r.fill_buf().map_err(|e| e.to_string())?.is_empty() {
        return Ok(None);
    }
    let mut tokens: Vec<String> = Vec::with_capacity(4);
    let mut token = String::new();
    let mut byte = [0u8; 1];
    let mut in_comment = false;
    while tokens.len() < 4 {
        if r.read(&mut byte).map_err(|e| e.to_string())? == 0 {
            return Err("stream ended inside a PGM header".into());
        }
        let c = byte[0];
        if in_comment {
            in_comment = c != b'\n';
            continue;
        }
        if c == b'#' {
            in_comment = true;
        } else if c.is_ascii_whitespace() {
            if !token.is_empty() {
                tokens.push(std::mem::take(&mut token));
            }
        } else {
            token.push(c as char);
            if token.len() > 20 {
                return Err("malformed PGM header".into());
            }
        }
    }
    let channels = match tokens[0].as_str() {
        "P5" => 1,
        "P6" => 3,
        other => return Err(format!("expected a P5 or P6 image, got '{other}'")),
    };
    let num = |s: &str, what: &str| {
        s.parse::<usize>()
            .map_err(|_| format!("bad PGM {what} '{s}'"))
    };
    let (w, h, maxval) = (
        num(&tokens[1], "width")?,
        num(&tokens[2], "height")?,
        num(&tokens[3], "maxval")?,
    );
    if maxval == 0 || maxval > 255 {
        return Err(format!("PGM maxval {maxval} is not 8-bit"));
    }
    if w == 0 || h == 0 || w.saturating_mul(h) > 1 << 28 {
        return Err(format!("PGM size {w}x{h} is not plausible"));
    }
    let mut data = vec![0u8; w * h * channels];
    r.read_exact(&mut data)
        .map_err(|e| format!("stream ended inside a {w}x{h} frame: {e}"))?;
    if maxval != 255 {
        for v in &mut data {
            *v = ((*v as usize * 255 + maxval / 2) / maxval).min(255) as u8;
        }
    }
    if channels == 3 {
        let rgb = data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        return RgbImage::from_vec(w, h, rgb)
            .map(|i| Some(Pixels::Rgb(i)))
            .map_err(|e| e.to_string());
    }
    Image::from_vec(w, h, data)
        .map(|i| Some(Pixels::Gray(i)))
        .map_err(|e| e.to_string())
}

struct VideoStream {
    path: PathBuf,
    /// Shared with [`LiveVideo::stopper`]: a watchdog may stop a stalled ffmpeg while the
    /// reader waits on its output.
    child: Arc<Mutex<Child>>,
    stdout: BufReader<ChildStdout>,
    count: usize,
    bayer: Option<crate::image::BayerPattern>,
}

/// A V4L2 capture device (`/dev/videoN`), read through ffmpeg's `v4l2` input.
pub fn is_v4l2_device(path: &Path) -> bool {
    path.to_str().is_some_and(|p| {
        p.strip_prefix("/dev/video")
            .is_some_and(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit()))
    })
}

/// The ffmpeg program to run.
fn ffmpeg_program() -> String {
    std::env::var(FFMPEG_ENV).unwrap_or_else(|_| "ffmpeg".into())
}

/// The creation time ffmpeg reports for a video file (its `creation_time` tag, as written:
/// ISO 8601, UTC in most containers), or `None` where it reports none or ffmpeg cannot be run.
pub fn video_creation_time(path: &Path) -> Option<String> {
    let out = Command::new(ffmpeg_program())
        .args(["-hide_banner", "-nostdin", "-i"])
        .arg(path)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .output()
        .ok()?;
    // With no output named ffmpeg fails, having printed the input's metadata.
    creation_time_in(&String::from_utf8_lossy(&out.stderr))
}

/// The first `creation_time` tag in ffmpeg's description of an input.
fn creation_time_in(report: &str) -> Option<String> {
    report.lines().find_map(|l| {
        let (key, value) = l.trim().split_once(':')?;
        (key.trim() == "creation_time")
            .then(|| value.trim().to_owned())
            .filter(|v| !v.is_empty())
    })
}

fn open_video(path: &Path, format: FrameFormat) -> Result<VideoStream, FrameError> {
    // Colour as RGB for a family that reads it; gray otherwise (a mosaic stays one channel).
    let (codec, pix_fmt) = if format.colour && format.bayer.is_none() {
        ("ppm", "rgb24")
    } else {
        ("pgm", "gray")
    };
    let mut command = Command::new(ffmpeg_program());
    command.args(["-v", "error", "-nostdin"]);
    let live = is_v4l2_device(path);
    if live {
        // A camera: no input buffering (each frame as soon as it is captured), and its errors
        // straight to our stderr (a pipe nobody reads until the end would fill in a long
        // flight and stall ffmpeg).
        command.args(["-fflags", "nobuffer", "-f", "v4l2"]);
    }
    let mut child = command
        .arg("-i")
        .arg(path)
        .args(["-f", "image2pipe", "-c:v", codec, "-pix_fmt", pix_fmt, "-"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(if live {
            Stdio::inherit()
        } else {
            Stdio::piped()
        })
        .spawn()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => FrameError::FfmpegMissing {
                path: path.to_owned(),
            },
            _ => FrameError::Video {
                path: path.to_owned(),
                message: e.to_string(),
            },
        })?;
    let stdout = child.stdout.take().ok_or_else(|| FrameError::Video {
        path: path.to_owned(),
        message: "no output pipe".into(),
    })?;
    Ok(VideoStream {
        path: path.to_owned(),
        child: Arc::new(Mutex::new(child)),
        stdout: BufReader::with_capacity(1 << 20, stdout),
        count: 0,
        bayer: format.bayer,
    })
}

impl VideoStream {
    /// The next frame, `None` at the end; an error ends the stream.
    fn next_frame(&mut self) -> Option<Result<Pixels, FrameError>> {
        match read_pnm(&mut self.stdout) {
            Ok(Some(img)) => {
                self.count += 1;
                Some(Ok(match (img, self.bayer) {
                    (Pixels::Gray(g), Some(p)) => Pixels::Bayer(g, p),
                    (other, _) => other,
                }))
            }
            Ok(None) => {
                let mut child = self.child.lock().unwrap_or_else(|e| e.into_inner());
                let mut stderr = String::new();
                if let Some(mut e) = child.stderr.take() {
                    let _ = e.read_to_string(&mut stderr);
                }
                let status = child.wait();
                match status {
                    Ok(s) if s.success() && self.count > 0 => None,
                    Ok(s) if s.success() => Some(Err(FrameError::Video {
                        path: self.path.clone(),
                        message: "no frames in the file".into(),
                    })),
                    Ok(s) => Some(Err(FrameError::Video {
                        path: self.path.clone(),
                        message: format!("ffmpeg exited with {s}: {}", stderr.trim()),
                    })),
                    Err(e) => Some(Err(FrameError::Video {
                        path: self.path.clone(),
                        message: e.to_string(),
                    })),
                }
            }
            Err(message) => {
                let mut child = self.child.lock().unwrap_or_else(|e| e.into_inner());
                let _ = child.kill();
                let _ = child.wait();
                Some(Err(FrameError::Video {
                    path: self.path.clone(),
                    message,
                }))
            }
        }
    }
}

impl Drop for VideoStream {
    fn drop(&mut self) {
        let mut child = self.child.lock().unwrap_or_else(|e| e.into_inner());
        let _ = child.kill();
        let _ = child.wait();
    }
}

/// A live camera through ffmpeg (`/dev/videoN`), read frame by frame, with a handle that
/// stops it from another thread (a watchdog, when the camera falls silent).
pub struct LiveVideo {
    stream: VideoStream,
}

/// Stops the ffmpeg of a [`LiveVideo`]; its reader then sees the end of the stream.
#[derive(Clone)]
pub struct VideoStopper(Arc<Mutex<Child>>);

impl VideoStopper {
    /// Kills the ffmpeg process (a no-op once it has ended).
    pub fn stop(&self) {
        let _ = self.0.lock().unwrap_or_else(|e| e.into_inner()).kill();
    }
}

impl LiveVideo {
    /// Starts ffmpeg on `path` for frames in `format`.
    pub fn open(path: &Path, format: FrameFormat) -> Result<Self, FrameError> {
        Ok(Self {
            stream: open_video(path, format)?,
        })
    }

    /// A handle that stops this ffmpeg.
    pub fn stopper(&self) -> VideoStopper {
        VideoStopper(self.stream.child.clone())
    }

    /// The next frame and its source name (`PATH#N`); `None` at the end; an error ends it.
    pub fn next_frame(&mut self) -> Option<(String, Result<Pixels, FrameError>)> {
        let source = format!("{}#{}", self.stream.path.display(), self.stream.count);
        self.stream.next_frame().map(|f| (source, f))
    }
}

/// Streams frames from expanded inputs, in order.
pub struct FrameReader {
    items: std::vec::IntoIter<InputItem>,
    video: Option<VideoStream>,
    index: usize,
    format: FrameFormat,
}

impl FrameReader {
    /// A reader over `inputs` (files, folders, videos).
    pub fn new(inputs: &[PathBuf]) -> Self {
        Self::from_items(expand_inputs(inputs))
    }

    /// A reader over already expanded inputs.
    pub fn from_items(items: Vec<InputItem>) -> Self {
        Self {
            items: items.into_iter(),
            video: None,
            index: 0,
            format: FrameFormat::default(),
        }
    }

    /// Frames in the form `format` asks for (by default gray, colour files by their luma).
    pub fn with_format(mut self, format: FrameFormat) -> Self {
        self.format = format;
        self
    }

    fn emit(&mut self, source: String, image: Result<Pixels, FrameError>) -> Frame {
        let f = Frame {
            index: self.index,
            source,
            image,
        };
        self.index += 1;
        f
    }
}

impl Iterator for FrameReader {
    type Item = Frame;

    fn next(&mut self) -> Option<Frame> {
        loop {
            if let Some(v) = &mut self.video {
                let n = v.count;
                let source = format!("{}#{n}", v.path.display());
                match v.next_frame() {
                    Some(Ok(img)) => return Some(self.emit(source, Ok(img))),
                    Some(Err(e)) => {
                        self.video = None;
                        return Some(self.emit(source, Err(e)));
                    }
                    None => self.video = None,
                }
            }
            match self.items.next()? {
                InputItem::Image(p) => {
                    let img = load_frame_as(&p, self.format);
                    return Some(self.emit(p.display().to_string(), img));
                }
                InputItem::Unreadable(p, message) => {
                    let e = FrameError::Read {
                        path: p.clone(),
                        message,
                    };
                    return Some(self.emit(p.display().to_string(), Err(e)));
                }
                InputItem::Video(p) => match open_video(&p, self.format) {
                    Ok(v) => self.video = Some(v),
                    Err(e) => return Some(self.emit(p.display().to_string(), Err(e))),
                },
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn reads_a_stream_of_pgm_frames() {
        let mut bytes = Vec::new();
        bytes.extend_from_slice(b"P5\n# made by a test\n3 2\n255\n");
        bytes.extend_from_slice(&[1, 2, 3, 4, 5, 6]);
        bytes.extend_from_slice(b"P5 2 1 15\n");
        bytes.extend_from_slice(&[0, 15]);
        let mut r = Cursor::new(bytes);
        let a = read_pgm(&mut r).unwrap().unwrap();
        assert_eq!((a.width(), a.height()), (3, 2));
        assert_eq!(a.as_slice(), &[1, 2, 3, 4, 5, 6]);
        let b = read_pgm(&mut r).unwrap().unwrap();
        assert_eq!(b.as_slice(), &[0, 255]);
        assert!(read_pgm(&mut r).unwrap().is_none());
    }

    #[test]
    fn a_ppm_stream_gives_rgb_frames_and_read_pgm_refuses_them() {
        let mut bytes = b"P6\n2 1\n255\n".to_vec();
        bytes.extend_from_slice(&[1, 2, 3, 4, 5, 6]);
        let f = read_pnm(&mut Cursor::new(bytes.clone())).unwrap().unwrap();
        let Pixels::Rgb(rgb) = f else {
            panic!("an RGB frame")
        };
        assert_eq!(rgb.as_slice(), &[[1, 2, 3], [4, 5, 6]]);
        assert!(read_pgm(&mut Cursor::new(bytes)).is_err());
    }

    #[test]
    fn files_come_in_the_form_asked_for() {
        use crate::image::{save_rgb, BayerPattern};
        let dir = tempfile::tempdir().unwrap();
        let (g, c) = (dir.path().join("g.png"), dir.path().join("c.png"));
        crate::image::save_gray(&g, &GrayImage::filled(4, 2, 9)).unwrap();
        save_rgb(&c, &RgbImage::filled(4, 2, [200, 100, 40])).unwrap();
        let read = |format| -> Vec<Pixels> {
            FrameReader::new(&[g.clone(), c.clone()])
                .with_format(format)
                .map(|f| f.image.unwrap())
                .collect()
        };
        let luma =
            crate::image::gray_from_rgb_bt601(&RgbImage::filled(4, 2, [200, 100, 40]).view());
        assert_eq!(
            read(FrameFormat::default()),
            [
                Pixels::Gray(GrayImage::filled(4, 2, 9)),
                Pixels::Gray(luma.clone())
            ]
        );
        let colour = FrameFormat {
            colour: true,
            bayer: Some(BayerPattern::Gbrg),
            max_size: Some((4, 2)),
        };
        assert_eq!(
            read(colour),
            [
                Pixels::Bayer(GrayImage::filled(4, 2, 9), BayerPattern::Gbrg),
                Pixels::Rgb(RgbImage::filled(4, 2, [200, 100, 40]))
            ]
        );
        let mosaic = FrameFormat {
            colour: false,
            bayer: Some(BayerPattern::Rggb),
            max_size: None,
        };
        assert_eq!(
            read(mosaic)[1],
            Pixels::Gray(luma),
            "a colour file is no mosaic"
        );
    }

    /// A PNG whose header declares `w`×`h` gray pixels, with four rows of data.
    fn png_claiming(w: u32, h: u32) -> Vec<u8> {
        fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let start = out.len();
            out.extend_from_slice(kind);
            out.extend_from_slice(data);
            let crc = crc32(&out[start..]);
            out.extend_from_slice(&crc.to_be_bytes());
        }
        fn crc32(bytes: &[u8]) -> u32 {
            let mut c = !0u32;
            for &b in bytes {
                c ^= b as u32;
                for _ in 0..8 {
                    c = if c & 1 != 0 {
                        0xEDB8_8320 ^ (c >> 1)
                    } else {
                        c >> 1
                    };
                }
            }
            !c
        }
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&w.to_be_bytes());
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
        chunk(&mut png, b"IHDR", &ihdr);
        // Stored (uncompressed) deflate blocks of zero rows.
        let rows = vec![0u8; 4 * (w as usize + 1)];
        let mut z = vec![0x78, 0x01];
        let blocks: Vec<&[u8]> = rows.chunks(65535).collect();
        for (i, block) in blocks.iter().enumerate() {
            z.push(u8::from(i + 1 == blocks.len()));
            let n = block.len() as u16;
            z.extend_from_slice(&n.to_le_bytes());
            z.extend_from_slice(&(!n).to_le_bytes());
            z.extend_from_slice(block);
        }
        chunk(&mut png, b"IDAT", &z);
        chunk(&mut png, b"IEND", &[]);
        png
    }

    #[test]
    fn a_file_declaring_more_than_the_cameras_frame_is_not_decoded() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bomb.png");
        std::fs::write(&path, png_claiming(100_000, 100_000)).unwrap();
        let format = FrameFormat {
            max_size: Some((1280, 1024)),
            ..FrameFormat::default()
        };
        let err = load_frame_as(&path, format).unwrap_err().to_string();
        assert!(
            err.contains("100000×100000")
                && err.contains("1280×1024")
                && err.contains("not decoded"),
            "{err}"
        );
        // A file of the camera's size (or smaller) is read as before.
        std::fs::write(&path, png_claiming(1280, 4)).unwrap();
        assert!(load_frame_as(&path, format).is_ok());
        std::fs::write(&path, png_claiming(1281, 4)).unwrap();
        assert!(load_frame_as(&path, format).is_err());
    }

    #[test]
    fn malformed_streams_are_errors() {
        for bad in [
            &b"P6\n1 1\n255\n\0\0"[..],
            b"P4\n1 1\n255\n\0",
            b"P5\n4 4\n255\n\x01\x02",
            b"P5\n0 4\n255\n",
            b"P5\n1 1\n",
        ] {
            assert!(read_pgm(&mut Cursor::new(bad.to_vec())).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn folders_are_sorted_and_bad_paths_become_error_frames() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["b.png", "a.png", "c.txt"] {
            let img = GrayImage::filled(4, 4, 9);
            if name.ends_with(".png") {
                crate::image::save_gray(&dir.path().join(name), &img).unwrap();
            } else {
                std::fs::write(dir.path().join(name), "x").unwrap();
            }
        }
        std::fs::write(dir.path().join("broken.png"), b"\x89PNG garbage").unwrap();
        let frames: Vec<Frame> =
            FrameReader::new(&[dir.path().to_owned(), dir.path().join("missing.png")]).collect();
        let names: Vec<String> = frames
            .iter()
            .map(|f| {
                Path::new(&f.source)
                    .file_name()
                    .unwrap()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        assert_eq!(names, ["a.png", "b.png", "broken.png", "missing.png"]);
        assert!(matches!(frames[0].image, Ok(Pixels::Gray(_))) && frames[1].image.is_ok());
        assert!(frames[2].image.is_err() && frames[3].image.is_err());
        assert_eq!(
            frames.iter().map(|f| f.index).collect::<Vec<_>>(),
            [0, 1, 2, 3]
        );
    }

    #[test]
    fn the_creation_time_is_read_from_ffmpegs_report() {
        let report =
            "Input #0, mov,mp4, from 'a.mov':\n  Metadata:\n    major_brand     : qt\n    \
                      creation_time   : 2026-12-24T23:30:00.000000Z\n  Duration: 00:00:01.00\n    \
                      Metadata:\n      creation_time   : 2026-12-24T23:31:00.000000Z\n";
        assert_eq!(
            creation_time_in(report).as_deref(),
            Some("2026-12-24T23:30:00.000000Z")
        );
        assert_eq!(creation_time_in("Input #0\n  Duration: N/A\n"), None);
    }

    #[test]
    fn missing_ffmpeg_is_a_clear_error() {
        // Point the reader at a program that does not exist (the variable is read per video).
        std::env::set_var(FFMPEG_ENV, "/nonexistent/ffmpeg-for-test");
        let frames: Vec<Frame> = FrameReader::new(&[PathBuf::from("flight.mp4")]).collect();
        std::env::remove_var(FFMPEG_ENV);
        assert_eq!(frames.len(), 1);
        let msg = frames[0].image.as_ref().unwrap_err().to_string();
        assert!(msg.contains("needs the ffmpeg program"), "{msg}");
    }

    #[test]
    fn v4l2_devices_are_videos() {
        assert!(is_v4l2_device(Path::new("/dev/video0")));
        assert!(is_v4l2_device(Path::new("/dev/video12")));
        assert!(!is_v4l2_device(Path::new("/dev/video")));
        assert!(!is_v4l2_device(Path::new("/dev/videoX")));
        assert!(!is_v4l2_device(Path::new("video0")));
        assert_eq!(
            expand_inputs(&[PathBuf::from("/dev/video3")]),
            vec![InputItem::Video(PathBuf::from("/dev/video3"))]
        );
    }
}
