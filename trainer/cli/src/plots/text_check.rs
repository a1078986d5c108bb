//! Checks a figure's text as plotters lays it out: every text element inside the image, no two overlapping. It reads
//! the SVG plotters writes (each `<text>` with its anchor point, alignment, size and rotation) and measures each
//! string with the embedded font, as the bitmap backend does when it draws the PNG twin: a title the PNG clips at the
//! image's edge lies outside the image here, and tick labels printed over each other overlap here.

use std::fmt;

use plotters::style::{FontDesc, FontFamily, FontStyle};

/// One text element's box, pixels (x right, y down).
#[derive(Debug, Clone, PartialEq)]
pub struct TextBox {
    /// The text, unescaped.
    pub text: String,
    /// Left edge.
    pub x0: f64,
    /// Top edge.
    pub y0: f64,
    /// Right edge.
    pub x1: f64,
    /// Bottom edge.
    pub y1: f64,
}

impl TextBox {
    /// Whether the two boxes share more than `tolerance` pixels in both directions.
    fn overlaps(&self, other: &TextBox, tolerance: f64) -> bool {
        let dx = self.x1.min(other.x1) - self.x0.max(other.x0);
        let dy = self.y1.min(other.y1) - self.y0.max(other.y0);
        dx > tolerance && dy > tolerance
    }
}

/// What is wrong with a figure's text.
#[derive(Debug, Clone, PartialEq)]
pub enum TextProblem {
    /// The SVG could not be read (no size, a `<text>` without a position or size).
    Unreadable(String),
    /// A text element reaches outside the image (the PNG clips it).
    Outside {
        /// The element.
        text: TextBox,
        /// The image's width and height, pixels.
        image: (f64, f64),
    },
    /// Two text elements overlap.
    Overlap(TextBox, TextBox),
}

impl fmt::Display for TextProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = |b: &TextBox| {
            format!(
                "\"{}\" at x {:.0}–{:.0}, y {:.0}–{:.0}",
                b.text, b.x0, b.x1, b.y0, b.y1
            )
        };
        match self {
            TextProblem::Unreadable(why) => write!(f, "unreadable SVG: {why}"),
            TextProblem::Outside { text, image } => write!(
                f,
                "{} reaches outside the {:.0}×{:.0} image: it is clipped",
                at(text),
                image.0,
                image.1
            ),
            TextProblem::Overlap(a, b) => write!(f, "{} overlaps {}", at(a), at(b)),
        }
    }
}

/// Pixels two boxes may share before they count as overlapping (the layout boxes are the glyphs' advance widths and
/// the em height, a little larger than the ink).
const OVERLAP_TOLERANCE_PX: f64 = 1.0;

/// Every problem of the text of `svg` (as plotters' SVG backend writes it); empty when there is none. Empty strings
/// are not drawn and are skipped.
pub fn check_svg_text(svg: &str) -> Vec<TextProblem> {
    if let Err(e) = super::register_embedded_font() {
        return vec![TextProblem::Unreadable(e.to_string())];
    }
    let (image, boxes) = match svg_text_boxes(svg) {
        Ok(read) => read,
        Err(why) => return vec![TextProblem::Unreadable(why)],
    };
    let mut problems = Vec::new();
    for b in &boxes {
        if b.x0 < 0.0 || b.y0 < 0.0 || b.x1 > image.0 || b.y1 > image.1 {
            problems.push(TextProblem::Outside {
                text: b.clone(),
                image,
            });
        }
    }
    for (i, a) in boxes.iter().enumerate() {
        for b in &boxes[i + 1..] {
            // The same text drawn twice in the same place (plotters' log axes repeat a power of ten as the last
            // minor tick of the decade below) looks like one.
            if a.overlaps(b, OVERLAP_TOLERANCE_PX) && a != b {
                problems.push(TextProblem::Overlap(a.clone(), b.clone()));
            }
        }
    }
    problems
}

/// The image's size and the box of every non-empty `<text>` of `svg`.
pub fn svg_text_boxes(svg: &str) -> Result<((f64, f64), Vec<TextBox>), String> {
    let root = svg
        .find("<svg")
        .map(|at| &svg[at..])
        .and_then(|s| s.find('>').map(|end| &s[..end]))
        .ok_or("no <svg> element")?;
    let number = |tag: &str, name: &str| -> Result<f64, String> {
        attribute(tag, name)
            .ok_or_else(|| format!("no {name} in {tag}>"))?
            .trim_end_matches("px")
            .parse::<f64>()
            .map_err(|e| format!("{name} of {tag}>: {e}"))
    };
    let image = (number(root, "width")?, number(root, "height")?);
    let mut boxes = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find("<text") {
        let after = &rest[start..];
        let open_end = after.find('>').ok_or("unterminated <text>")?;
        let tag = &after[..open_end];
        let content_start = open_end + 1;
        let close = after[content_start..]
            .find("</text>")
            .ok_or("a <text> without </text>")?;
        let text = unescape(after[content_start..content_start + close].trim());
        rest = &after[content_start + close..];
        if text.is_empty() {
            continue;
        }
        let (x, y) = (number(tag, "x")?, number(tag, "y")?);
        let em = number(tag, "font-size")?;
        let family = attribute(tag, "font-family").unwrap_or("sans-serif");
        let bold = attribute(tag, "font-weight") == Some("bold");
        // plotters writes the font size as its size / 1.24 (its em), and lays text out at its size.
        let font = FontDesc::new(
            FontFamily::Name(family),
            em * 1.24,
            if bold { FontStyle::Bold } else { FontStyle::Normal },
        );
        let ((lx0, ly0), (lx1, ly1)) = font
            .layout_box(&text)
            .map_err(|e| format!("cannot lay out \"{text}\": {e}"))?;
        let (width, height) = (f64::from(lx1 - lx0), f64::from(ly1 - ly0));
        let dx = match attribute(tag, "text-anchor") {
            Some("end") => -width,
            Some("middle") => -width / 2.0,
            _ => 0.0,
        };
        let dy = match attribute(tag, "dy") {
            Some("0.5ex") => -height / 2.0,
            Some("-0.5ex") => -height,
            _ => 0.0,
        };
        let degrees = attribute(tag, "transform")
            .and_then(|t| t.strip_prefix("rotate("))
            .and_then(|t| t.split(',').next())
            .map(|a| a.trim().parse::<f64>())
            .transpose()
            .map_err(|e| format!("transform of \"{text}\": {e}"))?
            .unwrap_or(0.0);
        let (sin, cos) = degrees.to_radians().sin_cos();
        let corners = [
            (dx, dy),
            (dx + width, dy),
            (dx, dy + height),
            (dx + width, dy + height),
        ]
        .map(|(px, py)| (x + px * cos - py * sin, y + px * sin + py * cos));
        let xs = corners.map(|c| c.0);
        let ys = corners.map(|c| c.1);
        let min = |v: [f64; 4]| v.into_iter().fold(f64::INFINITY, f64::min);
        let max = |v: [f64; 4]| v.into_iter().fold(f64::NEG_INFINITY, f64::max);
        boxes.push(TextBox {
            text,
            x0: min(xs),
            y0: min(ys),
            x1: max(xs),
            y1: max(ys),
        });
    }
    Ok((image, boxes))
}

/// The value of attribute `name` in an opening tag (`<text x="…" …`).
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let pattern = format!(" {name}=\"");
    let start = tag.find(&pattern)? + pattern.len();
    let end = tag[start..].find('"')?;
    Some(&tag[start..start + end])
}

fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;
    use plotters::style::text_anchor::{HPos, Pos, VPos};

    fn svg_of(
        size: (u32, u32),
        draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, plotters::coord::Shift>),
    ) -> String {
        crate::plots::register_embedded_font().unwrap();
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            draw(&root);
            root.present().unwrap();
        }
        svg
    }

    fn style(size: f64) -> TextStyle<'static> {
        TextStyle::from((crate::plots::FONT_FAMILY, size).into_font())
    }

    #[test]
    fn text_inside_and_apart_passes() {
        let svg = svg_of((400, 200), |root| {
            root.draw_text("left", &style(20.0), (10, 10)).unwrap();
            root.draw_text("right", &style(20.0), (200, 100)).unwrap();
        });
        assert_eq!(check_svg_text(&svg), vec![]);
        let (image, boxes) = svg_text_boxes(&svg).unwrap();
        assert_eq!(image, (400.0, 200.0));
        assert_eq!(boxes.len(), 2);
        assert!(
            boxes[0].x0 == 10.0 && boxes[0].x1 > 25.0 && boxes[0].y0 == 10.0,
            "{boxes:?}"
        );
    }

    #[test]
    fn text_past_an_edge_is_outside() {
        let svg = svg_of((400, 200), |root| {
            root.draw_text("a title too long for the image", &style(30.0), (250, 10))
                .unwrap();
        });
        let problems = check_svg_text(&svg);
        assert!(
            matches!(problems.as_slice(), [TextProblem::Outside { .. }]),
            "{problems:?}"
        );
    }

    #[test]
    fn a_rotated_axis_title_past_the_left_edge_is_outside() {
        // As plotters draws a y-axis title: rotated 270°, centred on its point, hanging from it.
        let rotated = style(20.0)
            .transform(FontTransform::Rotate270)
            .pos(Pos::new(HPos::Center, VPos::Top));
        let inside = svg_of((400, 300), |root| {
            root.draw_text("joint angle from upright (°)", &rotated, (5, 150))
                .unwrap();
        });
        assert_eq!(check_svg_text(&inside), vec![]);
        let (_, boxes) = svg_text_boxes(&inside).unwrap();
        // Rotated: tall and narrow, from x = 5 to the right.
        let b = &boxes[0];
        assert!(b.y1 - b.y0 > 3.0 * (b.x1 - b.x0), "{b:?}");
        assert!((b.x0 - 5.0).abs() < 1e-9, "{b:?}");
        let clipped = svg_of((400, 300), |root| {
            root.draw_text("joint angle from upright (°)", &rotated, (5, 40))
                .unwrap();
        });
        assert!(
            matches!(check_svg_text(&clipped).as_slice(), [TextProblem::Outside { .. }]),
            "{:?}",
            check_svg_text(&clipped)
        );
    }

    #[test]
    fn overlapping_labels_are_found() {
        let svg = svg_of((400, 200), |root| {
            root.draw_text("1.2999999999999998", &style(14.0), (100, 100))
                .unwrap();
            root.draw_text("1.4", &style(14.0), (120, 102)).unwrap();
        });
        let problems = check_svg_text(&svg);
        assert!(
            matches!(problems.as_slice(), [TextProblem::Overlap(a, b)] if a.text == "1.2999999999999998" && b.text == "1.4"),
            "{problems:?}"
        );
    }

    #[test]
    fn escaped_text_is_measured_as_drawn_and_empty_text_skipped() {
        let svg = svg_of((400, 200), |root| {
            root.draw_text("a < b & c", &style(14.0), (10, 10)).unwrap();
            root.draw_text("", &style(14.0), (10, 10)).unwrap();
        });
        let (_, boxes) = svg_text_boxes(&svg).unwrap();
        assert_eq!(boxes.len(), 1);
        assert_eq!(boxes[0].text, "a < b & c");
    }

    #[test]
    fn an_svg_without_a_size_is_unreadable() {
        assert!(matches!(
            check_svg_text("<text x=\"1\">a</text>").as_slice(),
            [TextProblem::Unreadable(_)]
        ));
    }
}
