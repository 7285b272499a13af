//! Text is drawn with the embedded font and nothing else: in this process no
//! font is registered until `register_fonts`, so plotters must fail to draw
//! text before and succeed after — proof that no system font (fontconfig,
//! font files) is ever consulted.
//!
//! One test only: font registration is process-wide.

use plotters::prelude::*;
use tros_runtime::output::register_fonts;

/// Draw "t (s)" on a white 200×60 bitmap; count the pixels it darkened.
fn draw_text() -> Result<usize, String> {
    let (w, h) = (200u32, 60u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.draw_text(
            "t (s) x (m)",
            &("sans-serif", 24).into_font().color(&BLACK),
            (5, 15),
        )
        .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(buf
        .chunks(3)
        .filter(|px| px.iter().all(|&c| c < 128))
        .count())
}

#[test]
fn text_needs_and_uses_only_the_embedded_font() {
    std::env::set_var("FONTCONFIG_FILE", "/nonexistent/fonts.conf");
    std::env::set_var("FONTCONFIG_PATH", "/nonexistent");
    assert!(
        draw_text().is_err(),
        "text drew without any registered font: a system font was used"
    );
    register_fonts().unwrap();
    register_fonts().unwrap(); // idempotent
    let dark = draw_text().unwrap();
    // 11 glyphs at 24 px cover a few hundred pixels; well short of the 12000.
    assert!((150..4000).contains(&dark), "{dark} dark pixels");
}
