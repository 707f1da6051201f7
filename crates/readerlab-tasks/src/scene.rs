//! What a viewer draws of a task: plain shapes in the task's own coordinates, named parts that
//! say how often they change. [`Task::scene`](crate::Task::scene) returns one; the Rerun
//! recordings (crate `readerlab-viz`) and the terminal drawing of the teleoperation loop
//! (crate `readerlab-demos`) render any scene the same way, so neither needs to know which task
//! it shows and a new task brings its own picture.
//!
//! Coordinates are the task's: 2-D scenes have y up (a viewer whose screen has y down flips
//! it), 3-D scenes are right-handed with x forward, y left, z up. A 2-D scene's points carry a
//! zero third coordinate.
//!
//! This is the viewer's picture; [`picture`](crate::picture) is the flat RGB image Gymnasium's
//! `render()` returns. They differ on purpose: a viewer shows labels, paths and see-through
//! parts, an image has none of them.

/// Red, green, blue, alpha.
pub type Rgba = [u8; 4];

/// Opacity of a target not reached yet (reached ones are opaque).
pub const FAINT: u8 = 70;

/// `colour` (RGB) at opacity `alpha`.
pub fn rgba(colour: [u8; 3], alpha: u8) -> Rgba {
    [colour[0], colour[1], colour[2], alpha]
}

/// Whether a scene is a plane or space.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimensions {
    /// The plane, y up; `Scene::extent` frames it.
    Two,
    /// Space, x forward, y left, z up.
    Three,
}

/// How often a part changes, so that a viewer logs it only then.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Changes {
    /// Never within a recording (a hill, a field): logged once.
    Never,
    /// At a reset and when the task's stage changes (targets reached).
    WithStage,
    /// Every step.
    EveryStep,
}

/// A part's geometry; each holds one or more elements (`colours`, `labels` and `glyphs` of the
/// part are per element, or one for all).
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Connected line strips `radius` thick.
    Strips { strips: Vec<Vec<[f32; 3]>>, radius: f32 },
    /// Points (discs in the plane) of the given radii.
    Points { centres: Vec<[f32; 3]>, radii: Vec<f32> },
    /// Solid balls (3-D).
    Spheres { centres: Vec<[f32; 3]>, radii: Vec<f32> },
    /// Arrows from `origins` along `vectors`.
    Arrows { origins: Vec<[f32; 3]>, vectors: Vec<[f32; 3]>, radius: f32 },
    /// Solid boxes, rotated by unit quaternions `[x, y, z, w]`.
    Boxes { centres: Vec<[f32; 3]>, half_sizes: Vec<[f32; 3]>, rotations: Vec<[f32; 4]> },
    /// Solid capsules from cap centre to cap centre.
    Capsules { starts: Vec<[f32; 3]>, ends: Vec<[f32; 3]>, radii: Vec<f32> },
    /// One point per line that the viewer joins, step by step, into the paths of the episode so
    /// far (cleared at each reset): where the car has been, a hand's trail.
    Trail { points: Vec<[f32; 3]>, radius: f32 },
}

impl Geometry {
    /// How many elements the part has.
    pub fn len(&self) -> usize {
        match self {
            Geometry::Strips { strips, .. } => strips.len(),
            Geometry::Points { centres, .. } | Geometry::Spheres { centres, .. } | Geometry::Boxes { centres, .. } => centres.len(),
            Geometry::Arrows { origins, .. } => origins.len(),
            Geometry::Capsules { starts, .. } => starts.len(),
            Geometry::Trail { points, .. } => points.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One named part of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Where it goes under the scene (a Rerun entity path below `/scene`, as `robot/heading`).
    pub name: &'static str,
    pub changes: Changes,
    pub geometry: Geometry,
    /// One colour per element, or one for all.
    pub colours: Vec<Rgba>,
    /// Hover text per element; empty for none.
    pub labels: Vec<String>,
    /// The character per element (or one for all) in a terminal drawing; empty: not drawn there.
    pub glyphs: Vec<char>,
    /// Later-drawn parts cover earlier ones in the plane.
    pub draw_order: f32,
}

impl Part {
    pub fn new(name: &'static str, changes: Changes, geometry: Geometry, colour: Rgba) -> Part {
        Part { name, changes, geometry, colours: vec![colour], labels: Vec::new(), glyphs: Vec::new(), draw_order: 0.0 }
    }

    pub fn colours(mut self, colours: Vec<Rgba>) -> Part {
        self.colours = colours;
        self
    }

    pub fn labels(mut self, labels: Vec<String>) -> Part {
        self.labels = labels;
        self
    }

    pub fn glyphs(mut self, glyphs: Vec<char>) -> Part {
        self.glyphs = glyphs;
        self
    }

    pub fn order(mut self, draw_order: f32) -> Part {
        self.draw_order = draw_order;
        self
    }

    /// The glyph of element `i`, if the part is drawn in a terminal.
    pub fn glyph(&self, i: usize) -> Option<char> {
        self.glyphs.get(i).or(self.glyphs.first()).copied()
    }
}

/// What a task looks like now.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub dimensions: Dimensions,
    /// The part of the plane worth showing, `[x_min, y_min, x_max, y_max]` (2-D scenes; a
    /// terminal drawing maps it onto its grid).
    pub extent: [f32; 4],
    pub parts: Vec<Part>,
}

impl Scene {
    pub fn plane(extent: [f32; 4]) -> Scene {
        Scene { dimensions: Dimensions::Two, extent, parts: Vec::new() }
    }

    pub fn space() -> Scene {
        Scene { dimensions: Dimensions::Three, extent: [0.0; 4], parts: Vec::new() }
    }

    pub fn add(&mut self, part: Part) {
        self.parts.push(part);
    }

    /// The part called `name`.
    pub fn part(&self, name: &str) -> Option<&Part> {
        self.parts.iter().find(|p| p.name == name)
    }

    /// The scene in `width` × `height` characters (2-D scenes; `None` for 3-D): the extent's
    /// border, then every part with glyphs in draw order — strips along their length, arrows at
    /// their tips (unless the tip shares the origin's cell), the rest at their centres.
    pub fn to_text(&self, width: usize, height: usize) -> Option<Vec<String>> {
        if self.dimensions != Dimensions::Two {
            return None;
        }
        let (width, height) = (width.max(8), height.max(4));
        let mut grid = vec![vec![' '; width]; height];
        for (r, row) in grid.iter_mut().enumerate() {
            for (c, ch) in row.iter_mut().enumerate() {
                *ch = match (r == 0 || r == height - 1, c == 0 || c == width - 1) {
                    (true, true) => '+',
                    (true, false) => '-',
                    (false, true) => '|',
                    _ => ' ',
                };
            }
        }
        let [x0, y0, x1, y1] = self.extent.map(f64::from);
        let (inner_w, inner_h) = (width - 2, height - 2);
        let cell = |p: [f32; 3]| -> Option<(usize, usize)> {
            let (x, y) = (f64::from(p[0]), f64::from(p[1]));
            if !(x.is_finite() && y.is_finite()) || x1 <= x0 || y1 <= y0 {
                return None;
            }
            let col = ((x - x0) / (x1 - x0) * (inner_w - 1) as f64).round().clamp(0.0, (inner_w - 1) as f64) as usize;
            let row = ((y1 - y) / (y1 - y0) * (inner_h - 1) as f64).round().clamp(0.0, (inner_h - 1) as f64) as usize;
            Some((row + 1, col + 1))
        };
        let put = |p: [f32; 3], glyph: char, grid: &mut Vec<Vec<char>>| {
            if let Some((r, c)) = cell(p) {
                grid[r][c] = glyph;
            }
        };
        let mut parts: Vec<&Part> = self.parts.iter().filter(|p| !p.glyphs.is_empty()).collect();
        parts.sort_by(|a, b| a.draw_order.total_cmp(&b.draw_order));
        for part in parts {
            match &part.geometry {
                Geometry::Strips { strips, .. } => {
                    for (i, strip) in strips.iter().enumerate() {
                        let glyph = part.glyph(i).unwrap_or('.');
                        for pair in strip.windows(2) {
                            // Enough samples that no cell along the segment is skipped.
                            let n = 2 * (inner_w + inner_h);
                            for k in 0..=n {
                                let t = k as f32 / n as f32;
                                put(std::array::from_fn(|d| pair[0][d] + t * (pair[1][d] - pair[0][d])), glyph, &mut grid);
                            }
                        }
                        if let [only] = strip.as_slice() {
                            put(*only, glyph, &mut grid);
                        }
                    }
                }
                Geometry::Arrows { origins, vectors, .. } => {
                    for (i, (o, v)) in origins.iter().zip(vectors).enumerate() {
                        let tip = std::array::from_fn(|d| o[d] + v[d]);
                        if cell(tip) != cell(*o) {
                            put(tip, part.glyph(i).unwrap_or('*'), &mut grid);
                        }
                    }
                }
                Geometry::Points { centres, .. } | Geometry::Spheres { centres, .. } | Geometry::Boxes { centres, .. } => {
                    for (i, c) in centres.iter().enumerate() {
                        put(*c, part.glyph(i).unwrap_or('o'), &mut grid);
                    }
                }
                Geometry::Capsules { starts, ends, .. } => {
                    for (i, (a, b)) in starts.iter().zip(ends).enumerate() {
                        put(std::array::from_fn(|d| (a[d] + b[d]) / 2.0), part.glyph(i).unwrap_or('o'), &mut grid);
                    }
                }
                Geometry::Trail { points, .. } => {
                    for (i, p) in points.iter().enumerate() {
                        put(*p, part.glyph(i).unwrap_or('.'), &mut grid);
                    }
                }
            }
        }
        Some(grid.into_iter().map(|row| row.into_iter().collect()).collect())
    }
}

/// A 2-D point of a scene.
pub fn flat(x: f64, y: f64) -> [f32; 3] {
    [x as f32, y as f32, 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_puts_parts_where_the_extent_maps_them() {
        let mut scene = Scene::plane([0.0, 0.0, 10.0, 10.0]);
        scene.add(
            Part::new("line", Changes::Never, Geometry::Strips { strips: vec![vec![flat(0.0, 0.0), flat(10.0, 0.0)]], radius: 0.1 }, [0; 4]).glyphs(vec!['.']),
        );
        scene.add(
            Part::new("dots", Changes::EveryStep, Geometry::Points { centres: vec![flat(0.0, 10.0), flat(10.0, 10.0)], radii: vec![1.0] }, [0; 4])
                .glyphs(vec!['A', 'B'])
                .order(2.0),
        );
        scene.add(Part::new("hidden", Changes::EveryStep, Geometry::Points { centres: vec![flat(5.0, 5.0)], radii: vec![1.0] }, [0; 4]));
        let text = scene.to_text(12, 7).unwrap();
        assert_eq!(text.len(), 7);
        assert_eq!(text[0], "+----------+");
        assert_eq!(text[1], "|A        B|", "the top corners of the extent");
        assert_eq!(text[5], "|..........|", "the strip along the bottom");
        assert!(!text.concat().contains('o'), "a part without glyphs is not drawn");
        assert_eq!(Scene::space().to_text(12, 7), None);
    }

    #[test]
    fn arrows_show_at_their_tips_unless_they_are_too_short() {
        let mut scene = Scene::plane([0.0, 0.0, 10.0, 10.0]);
        let arrow = |v: f32| Geometry::Arrows { origins: vec![flat(5.0, 5.0)], vectors: vec![[v, 0.0, 0.0]], radius: 0.1 };
        scene.add(Part::new("long", Changes::EveryStep, arrow(4.0), [0; 4]).glyphs(vec!['*']));
        scene.add(Part::new("short", Changes::EveryStep, arrow(0.01), [0; 4]).glyphs(vec!['#']));
        let text = scene.to_text(12, 12).unwrap().concat();
        assert!(text.contains('*') && !text.contains('#'));
    }
}
