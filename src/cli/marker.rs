//! `touchdown marker`: the printable marker.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;
use crate::image::{save_gray, save_rgb};
use crate::markers::Family;

/// Largest texture the command writes, pixels per side.
const MAX_PX: usize = 16384;

#[derive(Debug, Args)]
pub(crate) struct MarkerArgs {
    /// Marker family.
    #[arg(value_enum)]
    family: Family,
    /// Side of the printed square in metres (the whole image covers it).
    #[arg(long)]
    side_m: f64,
    /// Image size in pixels (N×N).
    #[arg(long, default_value_t = 1000)]
    px: usize,
    /// Output PNG.
    #[arg(short, long)]
    output: PathBuf,
    /// Also write an SVG (sized in millimetres) to this path.
    #[arg(long)]
    svg: Option<PathBuf>,
}

pub(crate) fn run(a: &MarkerArgs) -> Result<ExitCode, Error> {
    let side = super::positive("side-m", a.side_m)?;
    if !(8..=MAX_PX).contains(&a.px) {
        return Err(Error::Usage(format!(
            "--px must be between 8 and {MAX_PX}, got {}",
            a.px
        )));
    }
    let family = a.family.build(side)?;
    // A coloured print (balls) in RGB, the others in gray.
    match family.texture_rgb(a.px) {
        Some(rgb) => save_rgb(&a.output, &rgb)?,
        None => save_gray(&a.output, &family.texture(a.px))?,
    }
    if let Some(svg) = &a.svg {
        std::fs::write(svg, family.svg()).map_err(|e| Error::io("cannot write", svg, e))?;
    }
    Ok(ExitCode::SUCCESS)
}
