//! Pictures: a top-view canvas in world coordinates, colour maps, PNG and animated GIF.
//!
//! Drawing is plain software rasterization on an RGB buffer, deterministic byte for byte.

pub mod canvas;
pub mod color;
pub mod font;
pub mod output;

pub use canvas::{Canvas, View};
pub use color::Rgb;
pub use output::{VizError, save_gif, save_png};
