//! PNG beside every SVG, rasterised in pure Rust: usvg parses the SVG, tiny-skia draws it
//! (resvg). Text needs a font: usvg's fontdb loads the system's fonts once and the SVG's
//! generic `sans-serif` is mapped to the first of [`PREFERRED_FONTS`] found (Debian's
//! fonts-dejavu-core, installed by launch_scripts/setup.sh), else to any font there is.
//! With no font at all the PNG has no text (lines and discs only) and the caller says so.

use std::sync::Arc;

use resvg::tiny_skia;
use resvg::usvg::{self, fontdb};

/// Families tried, in order, for `sans-serif`.
pub const PREFERRED_FONTS: [&str; 4] = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans"];

/// Renders SVG text to PNG bytes with one font database.
pub struct Rasterizer {
    options: usvg::Options<'static>,
    /// The family `sans-serif` resolves to; `None` when the system has no font.
    pub font: Option<String>,
}

impl Rasterizer {
    /// With the system's fonts (module docs).
    pub fn with_system_fonts() -> Rasterizer {
        let mut db = fontdb::Database::new();
        db.load_system_fonts();
        Rasterizer::with_fonts(db)
    }

    /// With the fonts of `db` (none: no text).
    pub fn with_fonts(mut db: fontdb::Database) -> Rasterizer {
        let font = sans_serif_family(&db);
        if let Some(family) = &font {
            db.set_sans_serif_family(family.clone());
        }
        let options = usvg::Options {
            fontdb: Arc::new(db),
            ..usvg::Options::default()
        };
        Rasterizer { options, font }
    }

    /// The PNG of `svg` at its own pixel size, on white.
    pub fn png(&self, svg: &str) -> Result<Vec<u8>, String> {
        let tree = usvg::Tree::from_str(svg, &self.options).map_err(|e| e.to_string())?;
        let size = tree.size().to_int_size();
        let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
            .ok_or_else(|| format!("empty image {}x{}", size.width(), size.height()))?;
        pixmap.fill(tiny_skia::Color::WHITE);
        resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
        pixmap.encode_png().map_err(|e| e.to_string())
    }
}

/// The first preferred family in `db`, else the first family of any face.
fn sans_serif_family(db: &fontdb::Database) -> Option<String> {
    let families: Vec<&str> = db
        .faces()
        .flat_map(|f| f.families.iter().map(|(name, _)| name.as_str()))
        .collect();
    PREFERRED_FONTS
        .iter()
        .find(|p| families.contains(p))
        .map(|p| p.to_string())
        .or_else(|| families.first().map(|f| f.to_string()))
}
