//! Pictures of a run, written straight to PNG files so no external viewer is
//! needed.
//!
//! Particles are drawn as shaded spheres and mechanism parts as shaded
//! triangles, seen through an orthographic camera: a point's distance from the
//! camera does not change its size in the picture, so what you see can be
//! measured. Light comes from the camera's upper left. Nearer surfaces hide
//! farther ones, whether spheres or triangles.
//!
//! A [`Section`] cuts the scene with a plane and keeps only one side, for
//! looking inside things: cutting a soil bed through its middle shows a part
//! buried in it.
//!
//! ```no_run
//! use dibble::io::render::{Camera, Image, Scene, Sphere};
//!
//! let mut scene = Scene::default();
//! scene.spheres.push(Sphere { centre: [0.0, 0.0, 0.0], radius: 0.01, colour: [200, 120, 60] });
//! let camera = Camera::framing(&scene, [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], 0.05, 800.0 / 600.0);
//! let image = Image::render(&scene, &camera, 800, 600, [255, 255, 255]);
//! image.write_png(std::path::Path::new("run.png")).unwrap();
//! ```

use std::path::Path;

/// Share of a colour that is lit regardless of surface orientation, so faces
/// turned away from the light are still visible.
const AMBIENT: f64 = 0.35;
/// Share of a colour that follows the Lambert (cosine) law.
const DIFFUSE: f64 = 0.65;

/// A ball to draw, such as one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre, in metres.
    pub centre: [f64; 3],
    /// Radius, in metres. Zero, negative or non-finite radii are not drawn.
    pub radius: f64,
    /// Colour when fully lit.
    pub colour: [u8; 3],
}

/// A flat triangle to draw, such as one facet of a machine part's surface.
/// Both faces are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// Corners, in metres. Triangles with zero area are not drawn.
    pub vertices: [[f64; 3]; 3],
    /// Colour when fully lit.
    pub colour: [u8; 3],
}

/// Everything to draw in one picture.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// Particles.
    pub spheres: Vec<Sphere>,
    /// Facets of mechanism parts.
    pub triangles: Vec<Triangle>,
}

/// A cutting plane that keeps only the side `normal` points to.
///
/// A sphere is kept when its centre lies on that side (or on the plane); a
/// triangle is kept when any of its corners does, so a part reaching across
/// the plane stays whole. To look into a cut, point `normal` the same way as
/// the camera's direction: the near half is removed and the cut face looks at
/// the camera. A normal that is zero or not finite cuts nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section {
    /// Any point on the plane, in metres.
    pub point: [f64; 3],
    /// Direction, from the plane, of the side that is kept (need not be unit).
    pub normal: [f64; 3],
}

/// Orthographic camera: looks along `direction` (need not be unit), `up` hint,
/// the picture centred on `centre`, `width_m` metres across the picture's width.
///
/// Everything along the line of sight is visible, in front of `centre` or
/// behind it. If `up` is parallel to `direction`, another up is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Point shown at the middle of the picture, in metres.
    pub centre: [f64; 3],
    /// Direction the camera looks in.
    pub direction: [f64; 3],
    /// Direction that should point to the top of the picture; only its part
    /// across the line of sight matters.
    pub up: [f64; 3],
    /// Width of the picture in metres.
    pub width_m: f64,
}

impl Camera {
    /// A camera framing all the scene's spheres and triangles (with a margin fraction) looking along direction.
    ///
    /// `margin` is the fraction of the scene's extent left free on each side;
    /// `aspect` is the picture's width divided by its height. An empty scene
    /// gives a camera one metre wide centred on the origin.
    pub fn framing(
        scene: &Scene,
        direction: [f64; 3],
        up: [f64; 3],
        margin: f64,
        aspect: f64,
    ) -> Camera {
        let fallback = Camera {
            centre: [0.0; 3],
            direction,
            up,
            width_m: 1.0,
        };
        let Some(axes) = basis(direction, up) else {
            return fallback;
        };
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut include = |p: [f64; 3], pad: f64| {
            let c = axes.map(|a| dot(p, a));
            if c.iter().all(|v| v.is_finite()) {
                for k in 0..3 {
                    lo[k] = lo[k].min(c[k] - pad);
                    hi[k] = hi[k].max(c[k] + pad);
                }
            }
        };
        // Same validity rules as drawing, so skipped input cannot spoil the frame.
        for s in scene.spheres.iter().filter(|s| sphere_is_drawable(s)) {
            include(s.centre, s.radius);
        }
        for t in &scene.triangles {
            if triangle_normal(t).is_some() {
                for v in t.vertices {
                    include(v, 0.0);
                }
            }
        }
        if lo[0] > hi[0] {
            return fallback;
        }
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect
        } else {
            1.0
        };
        let margin = if margin.is_finite() && margin > 0.0 {
            margin
        } else {
            0.0
        };
        let span = (hi[0] - lo[0]).max((hi[1] - lo[1]) * aspect);
        let mut width_m = span * (1.0 + 2.0 * margin);
        if !(width_m.is_finite() && width_m > 0.0) {
            width_m = if span.is_finite() && span > 0.0 {
                span
            } else {
                1.0
            };
        }
        let mid = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let centre =
            [0, 1, 2].map(|k| axes[0][k] * mid[0] + axes[1][k] * mid[1] + axes[2][k] * mid[2]);
        Camera {
            centre,
            direction,
            up,
            width_m,
        }
    }
}

/// An RGB picture, rows from top to bottom, pixel (0, 0) at the top left.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Three bytes (red, green, blue) per pixel, row after row.
    pub rgb: Vec<u8>,
}

impl Image {
    /// A picture of one colour.
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Image {
        let pixels = width as usize * height as usize;
        Image {
            width,
            height,
            rgb: background.repeat(pixels),
        }
    }

    /// Draws the scene with a depth buffer.
    ///
    /// A camera that cannot be used (zero or non-finite direction, width or
    /// centre) gives a picture of the background only.
    pub fn render(
        scene: &Scene,
        camera: &Camera,
        width: u32,
        height: u32,
        background: [u8; 3],
    ) -> Image {
        Image::render_section(scene, camera, None, width, height, background)
    }

    /// Draws the scene like [`Image::render`], but with `section` given keeps
    /// only what lies on its positive side.
    pub fn render_section(
        scene: &Scene,
        camera: &Camera,
        section: Option<&Section>,
        width: u32,
        height: u32,
        background: [u8; 3],
    ) -> Image {
        let mut image = Image::new(width, height, background);
        let Some(view) = View::new(camera, width, height) else {
            return image;
        };
        let cut = section.and_then(Cut::new);
        let mut canvas = Canvas {
            width: width as usize,
            height: height as usize,
            rgb: &mut image.rgb,
            depth: vec![f64::INFINITY; width as usize * height as usize],
        };
        let light = view.light();
        for t in &scene.triangles {
            if cut.is_none_or(|c| t.vertices.iter().any(|&v| c.keeps(v))) {
                canvas.triangle(&view, light, t);
            }
        }
        // Front to back, so hidden spheres mostly fail the cheap depth test
        // before any square root is taken.
        let mut discs: Vec<Disc> = scene
            .spheres
            .iter()
            .filter(|s| cut.is_none_or(|c| c.keeps(s.centre)))
            .filter_map(|s| view.disc(s))
            .collect();
        discs.sort_unstable_by(|a, b| a.near.total_cmp(&b.near));
        for d in &discs {
            canvas.disc(d, view.scale);
        }
        image
    }

    /// Places several images side by side in one row (same height assumed, or pads), with a gap of `gap` pixels of `background` colour.
    ///
    /// Shorter images are centred vertically on `background`.
    pub fn row(images: &[Image], gap: u32, background: [u8; 3]) -> Image {
        let height = images.iter().map(|i| i.height).max().unwrap_or(0);
        let gaps =
            gap.saturating_mul(u32::try_from(images.len().saturating_sub(1)).unwrap_or(u32::MAX));
        let width = images.iter().fold(gaps, |w, i| w.saturating_add(i.width));
        let mut out = Image::new(width, height, background);
        let out_width = width as usize;
        let mut left = 0usize;
        for image in images {
            let w = image.width as usize;
            let top = ((height - image.height) / 2) as usize;
            for y in 0..image.height as usize {
                // Tolerates an `rgb` shorter than its stated size.
                let Some(src) = image.rgb.get(y * w * 3..(y + 1) * w * 3) else {
                    break;
                };
                let start = ((top + y) * out_width + left) * 3;
                out.rgb[start..start + w * 3].copy_from_slice(src);
            }
            left += w + gap as usize;
        }
        out
    }

    /// Reads an 8-bit RGB PNG (as [`Image::write_png`] writes them); errors name the path.
    pub fn read_png(path: &Path) -> Result<Image, String> {
        let shown = path.display();
        let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .map_err(|e| format!("{shown}: {e}"))?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| format!("{shown}: the picture is too large to read"))?;
        let mut rgb = vec![0; size];
        let info = reader
            .next_frame(&mut rgb)
            .map_err(|e| format!("{shown}: {e}"))?;
        if info.color_type != png::ColorType::Rgb || info.bit_depth != png::BitDepth::Eight {
            return Err(format!(
                "{shown}: expected an 8-bit RGB picture, found {:?} of {:?}",
                info.color_type, info.bit_depth
            ));
        }
        rgb.truncate(info.buffer_size());
        Ok(Image {
            width: info.width,
            height: info.height,
            rgb,
        })
    }

    /// Writes the image as an 8-bit RGB PNG; errors name the path.
    ///
    /// # Errors
    ///
    /// The file cannot be created or written, or `rgb` does not hold exactly
    /// `width × height` pixels.
    pub fn write_png(&self, path: &Path) -> Result<(), String> {
        let shown = path.display();
        let expected = self.width as usize * self.height as usize * 3;
        if self.rgb.len() != expected {
            return Err(format!(
                "{shown}: image has {} bytes of pixels, expected {expected} for {}x{}",
                self.rgb.len(),
                self.width,
                self.height
            ));
        }
        // Encoded in memory and renamed into place: a picture that exists is whole.
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| format!("{shown}: {e}"))?;
        writer
            .write_image_data(&self.rgb)
            .map_err(|e| format!("{shown}: {e}"))?;
        writer.finish().map_err(|e| format!("{shown}: {e}"))?;
        super::atomic::write_atomic_unsynced(path, &bytes)
    }
}

/// A valid section plane with a unit normal.
#[derive(Clone, Copy)]
struct Cut {
    point: [f64; 3],
    normal: [f64; 3],
}

impl Cut {
    fn new(section: &Section) -> Option<Cut> {
        let normal = normalize(section.normal)?;
        section.point.iter().all(|v| v.is_finite()).then_some(Cut {
            point: section.point,
            normal,
        })
    }

    /// False for non-finite points, so NaN input is dropped rather than kept.
    fn keeps(&self, p: [f64; 3]) -> bool {
        dot(sub(p, self.point), self.normal) >= 0.0
    }
}

/// The camera turned into a mapping from metres to pixels.
struct View {
    /// Unit vectors towards the picture's right, its top, and away from the viewer.
    axes: [[f64; 3]; 3],
    centre: [f64; 3],
    /// Pixels per metre.
    scale: f64,
    half_width: f64,
    half_height: f64,
}

impl View {
    fn new(camera: &Camera, width: u32, height: u32) -> Option<View> {
        let axes = basis(camera.direction, camera.up)?;
        let usable = width > 0
            && height > 0
            && camera.width_m.is_finite()
            && camera.width_m > 0.0
            && camera.centre.iter().all(|v| v.is_finite());
        usable.then(|| View {
            axes,
            centre: camera.centre,
            scale: f64::from(width) / camera.width_m,
            half_width: 0.5 * f64::from(width),
            half_height: 0.5 * f64::from(height),
        })
    }

    /// Pixel column, pixel row (both continuous, y down) and depth in metres
    /// (larger is farther).
    fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.centre);
        let [right, up, forward] = self.axes.map(|a| dot(d, a));
        [
            self.half_width + right * self.scale,
            self.half_height - up * self.scale,
            forward,
        ]
    }

    /// Unit vector in world axes towards a light at the upper left, slightly
    /// behind the camera.
    fn light(&self) -> [f64; 3] {
        let [r, u, f] = self.axes;
        let l = [0, 1, 2].map(|k| -r[k] + u[k] - f[k]);
        normalize(l).unwrap_or(l)
    }

    /// A sphere's projection, or `None` if it cannot or need not be drawn.
    fn disc(&self, s: &Sphere) -> Option<Disc> {
        if !sphere_is_drawable(s) {
            return None;
        }
        let [x, y, depth] = self.project(s.centre);
        let r = s.radius * self.scale;
        let inside = x + r >= 0.0
            && x - r <= 2.0 * self.half_width
            && y + r >= 0.0
            && y - r <= 2.0 * self.half_height;
        // The comparisons above are false for NaN, and this catches infinities.
        // `r * r` is needed per pixel, so it must not overflow either.
        (inside && depth.is_finite() && (r * r).is_finite()).then_some(Disc {
            x,
            y,
            r,
            depth,
            near: depth - s.radius,
            colour: s.colour,
        })
    }
}

/// A sphere seen by the camera, in pixels (position, radius) and metres (depths).
struct Disc {
    x: f64,
    y: f64,
    r: f64,
    depth: f64,
    /// Depth of the point nearest the camera.
    near: f64,
    colour: [u8; 3],
}

/// Colour and depth buffers being drawn into.
struct Canvas<'a> {
    width: usize,
    height: usize,
    rgb: &'a mut [u8],
    depth: Vec<f64>,
}

impl Canvas<'_> {
    fn plot(&mut self, index: usize, z: f64, colour: [u8; 3]) {
        if z < self.depth[index] {
            self.depth[index] = z;
            self.rgb[index * 3..index * 3 + 3].copy_from_slice(&colour);
        }
    }

    /// Range of pixel indices whose centres lie in `[lo, hi]`, clipped to `0..n`.
    fn span(lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
        let first = (lo - 0.5).ceil().max(0.0);
        let last = (hi - 0.5).floor().min(n as f64 - 1.0);
        (first <= last).then_some((first as usize, last as usize))
    }

    /// Draws a sphere as an exact impostor: depth and normal come from the
    /// sphere's equation at each pixel centre.
    fn disc(&mut self, d: &Disc, scale: f64) {
        // Light direction in (right, up, towards viewer) terms, matching `View::light`.
        let l = 1.0 / 3.0_f64.sqrt();
        if d.r < std::f64::consts::FRAC_1_SQRT_2 {
            // Too small to be sure of covering a pixel centre: one pixel, facing
            // the camera, so distant particles do not vanish.
            let (i, j) = (d.x.floor(), d.y.floor());
            if i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height {
                let index = j as usize * self.width + i as usize;
                self.plot(index, d.near, shade(d.colour, l));
            }
            return;
        }
        let r2 = d.r * d.r;
        let Some((j0, j1)) = Canvas::span(d.y - d.r, d.y + d.r, self.height) else {
            return;
        };
        for j in j0..=j1 {
            let dy = d.y - (j as f64 + 0.5);
            let chord2 = r2 - dy * dy;
            if chord2 < 0.0 {
                continue;
            }
            let half = chord2.sqrt();
            let Some((i0, i1)) = Canvas::span(d.x - half, d.x + half, self.width) else {
                continue;
            };
            let row = j * self.width;
            for i in i0..=i1 {
                let index = row + i;
                if d.near >= self.depth[index] {
                    continue;
                }
                let dx = i as f64 + 0.5 - d.x;
                let h = (r2 - dx * dx - dy * dy).max(0.0).sqrt();
                let z = d.depth - h / scale;
                // Normal is (dx, dy, h) / r in (right, up, towards viewer).
                let lambert = ((-dx + dy + h) * l / d.r).max(0.0);
                self.plot(index, z, shade(d.colour, lambert));
            }
        }
    }

    /// Rasterises a triangle with depth interpolated from its corners and one
    /// flat, two-sided shade.
    fn triangle(&mut self, view: &View, light: [f64; 3], t: &Triangle) {
        let Some(normal) = triangle_normal(t) else {
            return;
        };
        let p = t.vertices.map(|v| view.project(v));
        if !p.iter().flatten().all(|v| v.is_finite()) {
            return;
        }
        let area = edge(p[0], p[1], p[2]);
        // Seen edge-on: nothing to draw, and the weights below would blow up.
        if !(area.abs() >= 1e-12 && area.is_finite()) {
            return;
        }
        let (x_lo, x_hi) = min_max(p[0][0], p[1][0], p[2][0]);
        let (y_lo, y_hi) = min_max(p[0][1], p[1][1], p[2][1]);
        let Some((i0, i1)) = Canvas::span(x_lo, x_hi, self.width) else {
            return;
        };
        let Some((j0, j1)) = Canvas::span(y_lo, y_hi, self.height) else {
            return;
        };
        let colour = shade(t.colour, dot(normal, light).abs());
        let inv = 1.0 / area;
        for j in j0..=j1 {
            let y = j as f64 + 0.5;
            let row = j * self.width;
            for i in i0..=i1 {
                let q = [i as f64 + 0.5, y, 0.0];
                let w0 = edge(p[1], p[2], q) * inv;
                let w1 = edge(p[2], p[0], q) * inv;
                let w2 = edge(p[0], p[1], q) * inv;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * p[0][2] + w1 * p[1][2] + w2 * p[2][2];
                self.plot(row + i, z, colour);
            }
        }
    }
}

fn sphere_is_drawable(s: &Sphere) -> bool {
    s.radius.is_finite() && s.radius > 0.0 && s.centre.iter().all(|v| v.is_finite())
}

/// Unit normal, or `None` for zero-area or non-finite triangles.
fn triangle_normal(t: &Triangle) -> Option<[f64; 3]> {
    let [a, b, c] = t.vertices;
    normalize(cross(sub(b, a), sub(c, a)))
}

/// Unit vectors towards the picture's right, its top, and along the view.
fn basis(direction: [f64; 3], up: [f64; 3]) -> Option<[[f64; 3]; 3]> {
    let forward = normalize(direction)?;
    let hint = normalize(up)
        .filter(|u| dot(*u, forward).abs() < 1.0 - 1e-9)
        .unwrap_or_else(|| {
            // The world axis most across the view.
            let k = (0..3)
                .min_by(|&a, &b| forward[a].abs().total_cmp(&forward[b].abs()))
                .unwrap_or(0);
            let mut e = [0.0; 3];
            e[k] = 1.0;
            e
        });
    // forward × up points right for a viewer whose up is at the top.
    let right = normalize(cross(forward, hint))?;
    let top = cross(right, forward);
    Some([right, top, forward])
}

/// Twice the signed area of triangle (a, b, c) in the picture plane.
fn edge(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn min_max(a: f64, b: f64, c: f64) -> (f64, f64) {
    (a.min(b).min(c), a.max(b).max(c))
}

/// Colour lit by ambient light plus `lambert` (cosine of incidence) of diffuse.
fn shade(colour: [u8; 3], lambert: f64) -> [u8; 3] {
    let s = AMBIENT + DIFFUSE * lambert.clamp(0.0, 1.0);
    colour.map(|c| (f64::from(c) * s).round().clamp(0.0, 255.0) as u8)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Unit vector along `v`, or `None` if `v` is zero or not finite.
fn normalize(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(v, v).sqrt();
    (n.is_finite() && n > 0.0).then(|| v.map(|c| c / n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs::File;

    const W: u32 = 80;
    const H: u32 = 60;
    const BG: [u8; 3] = [255, 255, 255];
    const RED: [u8; 3] = [255, 0, 0];
    const GREEN: [u8; 3] = [0, 255, 0];
    const BLUE: [u8; 3] = [0, 0, 255];

    /// Looks down −z with +y at the top, so +x is to the right.
    fn camera(width_m: f64) -> Camera {
        Camera {
            centre: [0.0; 3],
            direction: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
            width_m,
        }
    }

    fn pixel(image: &Image, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * image.width + x) * 3) as usize;
        [image.rgb[i], image.rgb[i + 1], image.rgb[i + 2]]
    }

    fn sphere(centre: [f64; 3], radius: f64, colour: [u8; 3]) -> Sphere {
        Sphere {
            centre,
            radius,
            colour,
        }
    }

    /// Deterministic numbers in [0, 1) without a dependency.
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn centred_sphere_colours_centre_not_corners() {
        let scene = Scene {
            spheres: vec![sphere([0.0; 3], 0.2, RED)],
            ..Scene::default()
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        let c = pixel(&image, W / 2, H / 2);
        assert_ne!(c, BG);
        assert!(c[0] > 0 && c[1] == 0 && c[2] == 0, "{c:?}");
        for (x, y) in [(0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1)] {
            assert_eq!(pixel(&image, x, y), BG);
        }
    }

    #[test]
    fn up_is_top_and_right_is_right() {
        let scene = Scene {
            spheres: vec![
                sphere([0.0, 0.25, 0.0], 0.05, RED),
                sphere([0.3, 0.0, 0.0], 0.05, BLUE),
            ],
            ..Scene::default()
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        // 80 px per metre: 0.25 m up is 20 px above the centre row.
        assert_eq!(pixel(&image, W / 2, H / 2 - 20)[1..], [0, 0]);
        assert_eq!(pixel(&image, W / 2, H / 2 + 20), BG);
        assert_eq!(pixel(&image, W / 2 + 24, H / 2)[..2], [0, 0]);
        assert_eq!(pixel(&image, W / 2 - 24, H / 2), BG);
    }

    #[test]
    fn lit_from_upper_left() {
        let scene = Scene {
            spheres: vec![sphere([0.0; 3], 0.3, [200, 200, 200])],
            ..Scene::default()
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        let upper_left = pixel(&image, W / 2 - 12, H / 2 - 12)[0];
        let lower_right = pixel(&image, W / 2 + 12, H / 2 + 12)[0];
        assert!(upper_left > lower_right, "{upper_left} <= {lower_right}");
    }

    #[test]
    fn nearer_sphere_hides_farther() {
        // Camera looks down −z, so larger z is nearer. Both orders must agree.
        let far = sphere([0.0, 0.0, -1.0], 0.2, GREEN);
        let near = sphere([0.0, 0.0, 1.0], 0.1, RED);
        for spheres in [vec![far, near], vec![near, far]] {
            let scene = Scene {
                spheres,
                ..Scene::default()
            };
            let image = Image::render(&scene, &camera(1.0), W, H, BG);
            let c = pixel(&image, W / 2, H / 2);
            assert!(c[0] > 0 && c[1] == 0, "{c:?}");
        }
    }

    fn big_triangle(z: f64, colour: [u8; 3]) -> Triangle {
        Triangle {
            vertices: [[-0.3, -0.3, z], [0.3, -0.3, z], [0.0, 0.3, z]],
            colour,
        }
    }

    #[test]
    fn triangle_covering_centre_is_drawn() {
        let scene = Scene {
            triangles: vec![big_triangle(0.0, BLUE)],
            ..Scene::default()
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        let c = pixel(&image, W / 2, H / 2);
        assert!(c[2] > 0 && c[0] == 0 && c[1] == 0, "{c:?}");
        // (-0.25, 0.25) is inside the bounding box but outside the triangle.
        assert_eq!(pixel(&image, W / 2 - 20, H / 2 - 20), BG);
        assert_eq!(pixel(&image, 0, 0), BG);
    }

    #[test]
    fn depth_buffer_is_shared_by_spheres_and_triangles() {
        let ball = sphere([0.0; 3], 0.1, RED);
        for (z, expect_blue) in [(0.5, true), (-0.5, false)] {
            let scene = Scene {
                spheres: vec![ball],
                triangles: vec![big_triangle(z, BLUE)],
            };
            let c = pixel(&Image::render(&scene, &camera(1.0), W, H, BG), W / 2, H / 2);
            assert_eq!(c[2] > 0, expect_blue, "z = {z}: {c:?}");
            assert_eq!(c[0] > 0, !expect_blue, "z = {z}: {c:?}");
        }
    }

    #[test]
    fn depth_is_tested_per_pixel() {
        // A plane at z = 0.1 cuts a ball of radius 0.2: the ball shows inside
        // radius sqrt(0.03) ≈ 0.173 m (13.9 px), the plane in the ring outside it.
        let plane = Triangle {
            vertices: [[-1.0, -1.0, 0.1], [1.0, -1.0, 0.1], [0.0, 1.0, 0.1]],
            colour: BLUE,
        };
        let scene = Scene {
            spheres: vec![sphere([0.0; 3], 0.2, RED)],
            triangles: vec![plane],
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        assert_eq!(pixel(&image, W / 2 + 10, H / 2)[2], 0);
        assert_eq!(pixel(&image, W / 2 + 15, H / 2)[0], 0);
        // Triangles are drawn in input order, so the far one comes last here.
        let scene = Scene {
            triangles: vec![big_triangle(0.5, GREEN), big_triangle(-0.5, BLUE)],
            ..Scene::default()
        };
        let c = pixel(&Image::render(&scene, &camera(1.0), W, H, BG), W / 2, H / 2);
        assert!(c[1] > 0 && c[2] == 0, "{c:?}");
    }

    #[test]
    fn section_keeps_only_positive_side() {
        let scene = Scene {
            spheres: vec![
                sphere([-0.25, 0.0, 0.0], 0.05, RED),
                sphere([0.25, 0.0, 0.0], 0.05, GREEN),
            ],
            triangles: vec![
                Triangle {
                    vertices: [[-0.3, 0.2, 0.0], [-0.2, 0.2, 0.0], [-0.25, 0.28, 0.0]],
                    colour: BLUE,
                },
                // Straddles the plane, so is kept whole.
                Triangle {
                    vertices: [[-0.1, -0.2, 0.0], [0.1, -0.2, 0.0], [0.0, -0.28, 0.0]],
                    colour: BLUE,
                },
            ],
        };
        let cut = Section {
            point: [0.0; 3],
            normal: [2.0, 0.0, 0.0],
        };
        let image = Image::render_section(&scene, &camera(1.0), Some(&cut), W, H, BG);
        // Sphere centres at ±20 px from the middle column.
        assert_eq!(pixel(&image, W / 2 - 20, H / 2), BG);
        assert_ne!(pixel(&image, W / 2 + 20, H / 2), BG);
        assert_eq!(pixel(&image, W / 2 - 20, H / 2 - 19), BG);
        assert_ne!(pixel(&image, W / 2 - 4, H / 2 + 17), BG);
        // Without the cut both spheres and both triangles show.
        let whole = Image::render(&scene, &camera(1.0), W, H, BG);
        assert_ne!(pixel(&whole, W / 2 - 20, H / 2), BG);
        assert_ne!(pixel(&whole, W / 2 - 20, H / 2 - 19), BG);
    }

    #[test]
    fn framing_contains_every_sphere() {
        let mut seed = 7;
        let spheres: Vec<Sphere> = (0..200)
            .map(|_| {
                let c = [0; 3].map(|_| 3.0 * lcg(&mut seed) - 1.0);
                sphere(c, 0.01 + 0.1 * lcg(&mut seed), RED)
            })
            .collect();
        let scene = Scene {
            spheres,
            ..Scene::default()
        };
        let (w, h) = (160, 90);
        let aspect = f64::from(w) / f64::from(h);
        for (direction, up) in [
            ([1.0, 2.0, -0.5], [0.0, 0.0, 1.0]),
            ([0.0, 0.0, -3.0], [0.0, 0.0, 1.0]),
            ([0.0, -1.0, 0.0], [1.0, 0.0, 0.2]),
        ] {
            let cam = Camera::framing(&scene, direction, up, 0.05, aspect);
            let view = View::new(&cam, w, h).expect("usable camera");
            for s in &scene.spheres {
                let [x, y, _] = view.project(s.centre);
                let r = s.radius * view.scale;
                assert!(x - r >= 0.0 && x + r <= f64::from(w), "x {x} r {r}");
                assert!(y - r >= 0.0 && y + r <= f64::from(h), "y {y} r {r}");
            }
            // The margin leaves the border empty, and something is drawn.
            let image = Image::render(&scene, &cam, w, h, BG);
            for x in 0..w {
                assert_eq!(pixel(&image, x, 0), BG);
                assert_eq!(pixel(&image, x, h - 1), BG);
            }
            for y in 0..h {
                assert_eq!(pixel(&image, 0, y), BG);
                assert_eq!(pixel(&image, w - 1, y), BG);
            }
            assert!(image.rgb.chunks(3).any(|c| c != BG));
        }
    }

    #[test]
    fn row_width_is_sum_of_widths_and_gaps() {
        let images = [
            Image::new(10, 5, RED),
            Image::new(20, 7, GREEN),
            Image::new(30, 6, BLUE),
        ];
        let row = Image::row(&images, 4, BG);
        assert_eq!(row.width, 10 + 20 + 30 + 2 * 4);
        assert_eq!(row.height, 7);
        assert_eq!(row.rgb.len(), (row.width * row.height * 3) as usize);
        assert_eq!(pixel(&row, 0, 0), BG); // padding above the shorter image
        assert_eq!(pixel(&row, 0, 1), RED);
        assert_eq!(pixel(&row, 11, 3), BG); // gap
        assert_eq!(pixel(&row, 14, 0), GREEN);
        assert_eq!(pixel(&row, 67, 6), BG);
        assert_eq!(pixel(&row, 67, 5), BLUE);
        assert_eq!(Image::row(&[], 4, BG).width, 0);
    }

    #[test]
    fn png_round_trip() {
        let mut image = Image::new(7, 5, [10, 20, 30]);
        image.rgb[(2 * 7 + 3) * 3..(2 * 7 + 3) * 3 + 3].copy_from_slice(&[200, 100, 50]);
        let path = std::env::temp_dir().join(format!("render-test-{}.png", std::process::id()));
        image.write_png(&path).unwrap();
        let file = std::io::BufReader::new(File::open(&path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!((info.width, info.height), (7, 5));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        assert_eq!(&buf[(2 * 7 + 3) * 3..(2 * 7 + 3) * 3 + 3], &[200, 100, 50]);
        assert_eq!(&buf[..3], &[10, 20, 30]);
    }

    #[test]
    fn read_png_gives_back_what_write_png_wrote() {
        let mut image = Image::new(6, 4, [1, 2, 3]);
        image.rgb[9..12].copy_from_slice(&[250, 0, 7]);
        let path = std::env::temp_dir().join(format!("render-read-{}.png", std::process::id()));
        image.write_png(&path).unwrap();
        let back = Image::read_png(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back, image);
        let missing = Image::read_png(Path::new("/nonexistent-render-dir/p.png")).unwrap_err();
        assert!(
            missing.contains("/nonexistent-render-dir/p.png"),
            "{missing}"
        );
    }

    #[test]
    fn png_error_names_path() {
        let path = Path::new("/nonexistent-render-dir/picture.png");
        let err = Image::new(2, 2, BG).write_png(path).unwrap_err();
        assert!(err.contains("/nonexistent-render-dir/picture.png"), "{err}");
    }

    #[test]
    fn degenerate_input_is_skipped() {
        let nan = f64::NAN;
        let scene = Scene {
            spheres: vec![
                sphere([nan, 0.0, 0.0], 0.1, RED),
                sphere([0.0; 3], nan, RED),
                sphere([0.0; 3], 0.0, RED),
                sphere([0.0; 3], -1.0, RED),
                sphere([0.0, f64::INFINITY, 0.0], 0.1, RED),
                sphere([0.0; 3], f64::INFINITY, RED),
                sphere([1e200, 0.0, 0.0], 1.0, RED),
                sphere([0.0; 3], 1e300, RED),
            ],
            triangles: vec![
                Triangle {
                    vertices: [[0.0; 3], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]],
                    colour: BLUE,
                },
                Triangle {
                    vertices: [[nan; 3], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
                    colour: BLUE,
                },
                // Edge-on to the camera.
                Triangle {
                    vertices: [[0.0; 3], [0.1, 0.0, 0.0], [0.0, 0.0, 0.1]],
                    colour: BLUE,
                },
            ],
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        assert!(image.rgb.chunks(3).all(|c| c == BG));
        let cam = Camera::framing(&scene, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 0.1, 1.0);
        assert!(cam.width_m.is_finite() && cam.width_m > 0.0);
        let cut = Section {
            point: [nan; 3],
            normal: [0.0; 3],
        };
        Image::render_section(&scene, &cam, Some(&cut), W, H, BG);
        // Unusable cameras and sizes give background, not a panic.
        for bad in [
            Camera {
                width_m: nan,
                ..camera(1.0)
            },
            Camera {
                direction: [0.0; 3],
                ..camera(1.0)
            },
            Camera {
                up: [0.0, 0.0, 1.0],
                ..camera(1.0)
            },
            Camera {
                centre: [nan; 3],
                ..camera(1.0)
            },
        ] {
            Image::render(&scene, &bad, W, H, BG);
        }
        assert!(Image::render(&scene, &camera(1.0), 0, 0, BG).rgb.is_empty());
    }

    #[test]
    fn nan_sphere_does_not_panic() {
        let scene = Scene {
            spheres: vec![
                sphere([f64::NAN; 3], 0.1, RED),
                sphere([0.0; 3], 0.1, GREEN),
            ],
            ..Scene::default()
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        assert_eq!(pixel(&image, W / 2, H / 2)[0], 0);
        let cam = Camera::framing(&scene, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], 0.1, 1.0);
        assert!((cam.width_m - 0.24).abs() < 1e-12, "{}", cam.width_m);
    }

    #[test]
    fn tiny_sphere_still_shows() {
        let scene = Scene {
            spheres: vec![sphere([0.001, 0.001, 0.0], 1e-4, RED)],
            ..Scene::default()
        };
        let image = Image::render(&scene, &camera(1.0), W, H, BG);
        assert_eq!(image.rgb.chunks(3).filter(|c| *c != BG).count(), 1);
    }

    /// Run with `cargo test --release -- --ignored --nocapture`.
    #[test]
    #[ignore = "timing; run in release"]
    fn timing_100k_spheres_10k_triangles() {
        let mut seed = 1;
        let spheres: Vec<Sphere> = (0..100_000)
            .map(|_| {
                let c = [
                    0.4 * lcg(&mut seed),
                    0.2 * lcg(&mut seed),
                    0.15 * lcg(&mut seed),
                ];
                let shade = (100.0 + 100.0 * lcg(&mut seed)) as u8;
                sphere(c, 0.002 + 0.002 * lcg(&mut seed), [shade, 120, 60])
            })
            .collect();
        // A 100 x 50 grid of quads (10,000 triangles): a wavy plate through the bed.
        let mut triangles = Vec::new();
        let at = |i: usize, j: usize| {
            let (x, z) = (0.4 * i as f64 / 100.0, 0.15 * j as f64 / 50.0);
            [x, 0.1 + 0.02 * (20.0 * x).sin(), z]
        };
        for i in 0..100 {
            for j in 0..50 {
                let colour = [90, 90, 200];
                triangles.push(Triangle {
                    vertices: [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    colour,
                });
                triangles.push(Triangle {
                    vertices: [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    colour,
                });
            }
        }
        let scene = Scene { spheres, triangles };
        let direction = [0.3, 1.0, -0.4];
        let up = [0.0, 0.0, 1.0];
        let cam = Camera::framing(&scene, direction, up, 0.03, 800.0 / 600.0);
        let cut = Section {
            point: [0.2, 0.1, 0.0],
            normal: direction,
        };
        let start = std::time::Instant::now();
        let whole = Image::render(&scene, &cam, 800, 600, BG);
        let t_whole = start.elapsed();
        let start = std::time::Instant::now();
        let section = Image::render_section(&scene, &cam, Some(&cut), 800, 600, BG);
        let t_cut = start.elapsed();
        println!("100k spheres + 10k triangles, 800x600: {t_whole:?} whole, {t_cut:?} cut");
        let path = std::env::temp_dir().join("render-timing.png");
        Image::row(&[whole, section], 10, BG)
            .write_png(&path)
            .unwrap();
        println!("wrote {}", path.display());
    }
}
