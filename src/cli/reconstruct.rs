//! `deformnet reconstruct`: images in, reconstructed clouds, meshes and previews out.

use std::path::{Path, PathBuf};
use std::time::Instant;

use deformnet::data::Category;
use deformnet::data::user_image::{MaskSource, frame_object};
use deformnet::reconstruct::{CategorySource, ImageReconstruction, ReconstructOptions, Reconstruction, Reconstructor};
use deformnet::render::label::{caption, with_headers};
use deformnet::render::{Camera, R2N2_FOV_DEG, R2N2_IMAGE_SIZE, ViewParams, render_mesh};
use deformnet::train::checkpoint::PARTIAL_PREFIX;
use deformnet::{Error, Result, io};
use image::RgbaImage;

use super::GlobalArgs;
use super::model::ModelArg;

#[derive(Debug, clap::Args)]
pub struct ReconstructArgs {
    /// Images (PNG or JPEG, any size), or folders of them.
    #[arg(long, required = true, num_args = 1..)]
    pub image: Vec<PathBuf>,
    #[command(flatten)]
    pub model: ModelArg,
    /// The object's category; default: the majority of the nearest templates.
    #[arg(long)]
    pub category: Option<Category>,
    /// Points of the output cloud (1024 and 16384 are the template's own samples).
    #[arg(long, default_value_t = 1024)]
    pub points: usize,
    /// Reconstruct from each of the K nearest templates.
    #[arg(long, default_value_t = 1)]
    pub k: usize,
    /// Write the retrieved template undeformed (the Rtrv baseline).
    #[arg(long)]
    pub no_deform: bool,
    /// A mask image (non-zero = object) for a single image without a plain or transparent background.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Output folder: one subfolder per image.
    #[arg(long)]
    pub out: PathBuf,
}

fn collect_images(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| Error::io(p, e))?
                .flatten()
                .map(|e| e.path())
                .filter(|f| {
                    f.extension()
                        .and_then(|e| e.to_str())
                        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
                })
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(Error::InvalidArgument(format!("{} holds no PNG or JPEG image", p.display())));
            }
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// The image as the network takes it: a 137 x 137 rendering with a transparent background is
/// used as it is; anything else is cut out and framed like one.
pub fn load_input(path: &Path, mask: Option<&Path>) -> Result<(RgbaImage, Option<MaskSource>)> {
    let image = io::load_image_rgba(path)?;
    let is_rendering = image.dimensions() == (R2N2_IMAGE_SIZE, R2N2_IMAGE_SIZE) && image.pixels().any(|p| p[3] == 0);
    if is_rendering && mask.is_none() {
        return Ok((image, None));
    }
    let mask = match mask {
        Some(m) => Some(image::DynamicImage::ImageRgba8(io::load_image_rgba(m)?).to_luma8()),
        None => None,
    };
    let (framed, source) = frame_object(&image, mask.as_ref()).map_err(|e| e.in_file(path))?;
    Ok((framed, Some(source)))
}

/// The default camera of the previews when the input's own view is unknown.
pub fn default_view() -> ViewParams {
    ViewParams { azimuth_deg: 45.0, elevation_deg: 25.0, inplane_deg: 0.0, distance: 1.6, fov_deg: R2N2_FOV_DEG }
}

/// The preview's column headers.
pub const PREVIEW_HEADERS: [&str; 3] = ["input", "template", "deformed"];

/// Chamfer distances of the template and of the result to a known truth, for the captions.
#[derive(Debug, Clone, Copy)]
pub struct KnownCd {
    pub template: f64,
    pub result: f64,
}

/// Input, template and result side by side, 256 px each, the meshes seen from `view`, with
/// `captions` at the bottom of the panels. No headers: [`with_headers`] adds them, once above a
/// stack of rows.
pub fn preview_row(
    input: &RgbaImage,
    template: &deformnet::geometry::TriMesh,
    result: &deformnet::geometry::TriMesh,
    view: &ViewParams,
    captions: &[String; 3],
) -> Result<RgbaImage> {
    let cam = Camera::from_view(view, 256, 256)?;
    let mut sheet = RgbaImage::from_pixel(768, 256, image::Rgba([255, 255, 255, 255]));
    let input = image::imageops::resize(input, 256, 256, image::imageops::FilterType::Triangle);
    image::imageops::overlay(&mut sheet, &input, 0, 0);
    image::imageops::overlay(&mut sheet, &render_mesh(template, &cam, [150, 150, 190]), 256, 0);
    image::imageops::overlay(&mut sheet, &render_mesh(result, &cam, [200, 110, 70]), 512, 0);
    for (k, text) in captions.iter().enumerate() {
        caption(&mut sheet, text, (256 * k as u32, 0, 256))?;
    }
    Ok(sheet)
}

/// What the panels of reconstruction `r` say: the category (and whether it was given), the
/// template and its retrieval distance, and the CDs when a truth is known.
fn preview_captions(result: &ImageReconstruction, r: &Reconstruction, cd: Option<KnownCd>) -> [String; 3] {
    let given = if result.category_source == CategorySource::Given { " (given)" } else { "" };
    let input = format!("{}{given}", result.category.name());
    let template = match cd {
        Some(cd) => format!("CD {:.4} (Rtrv), {}", cd.template, r.template.id),
        None => format!("dist {:.3}, {}", r.distance, r.template.id),
    };
    let output = match cd {
        Some(cd) => format!("CD {:.4} (Ours)", cd.result),
        None => format!("{} points", r.points.len()),
    };
    [input, template, output]
}

pub use deformnet::io::write_png;

/// Writes each reconstruction of `result` under `dir` (`points.ply`, `mesh.obj`, `preview.png`,
/// with a `-K` suffix past the first) and returns the JSON summary and the previews' rows
/// without their headers. `truth_cd`, when known, is the first reconstruction's.
pub fn write_result(
    dir: &Path,
    input: &RgbaImage,
    result: &ImageReconstruction,
    reconstructor: &Reconstructor,
    view: &ViewParams,
    truth_cd: Option<KnownCd>,
) -> Result<(serde_json::Value, Vec<RgbaImage>)> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut outputs = Vec::new();
    let mut previews = Vec::new();
    for (k, r) in result.reconstructions.iter().enumerate() {
        let suffix = if k == 0 { String::new() } else { format!("-{k}") };
        let cloud = deformnet::geometry::PointCloud::new(r.points.clone())?;
        io::write_points(dir.join(format!("points{suffix}.ply")), &cloud)?;
        io::write_obj(dir.join(format!("mesh{suffix}.obj")), &r.mesh)?;
        let template_mesh = reconstructor.template_mesh(&r.template)?;
        let captions = preview_captions(result, r, truth_cd.filter(|_| k == 0));
        let row = preview_row(input, &template_mesh, &r.mesh, view, &captions)?;
        write_png(dir.join(format!("preview{suffix}.png")), &with_headers(&row, &PREVIEW_HEADERS)?)?;
        previews.push(row);
        outputs.push(serde_json::json!({
            "template": { "category": r.template.category.name(), "id": r.template.id, "distance": r.distance },
            "points": r.points.len(),
            "files": [format!("points{suffix}.ply"), format!("mesh{suffix}.obj"), format!("preview{suffix}.png")],
        }));
    }
    let hits: Vec<serde_json::Value> =
        result.hits.iter().map(|h| serde_json::json!({ "id": h.key.id, "distance": h.distance })).collect();
    let summary = serde_json::json!({
        "category": result.category.name(),
        "category_source": result.category_source,
        "retrieved": hits,
        "reconstructions": outputs,
        "timings_ms": result.timings,
    });
    Ok((summary, previews))
}

/// Writes one image's folder `out/stem` whole: `write` fills a hidden folder beside it (and its
/// `summary.json` is added), which is then renamed into place. A failed image leaves nothing, and
/// two processes writing the same image never mix their files: the last rename wins.
fn write_image_folder(
    out: &Path,
    stem: &str,
    write: impl FnOnce(&Path) -> Result<serde_json::Value>,
) -> Result<serde_json::Value> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let partial = tempfile::Builder::new()
        .prefix(&format!("{PARTIAL_PREFIX}{stem}-"))
        .tempdir_in(out)
        .map_err(|e| Error::io(out, e))?;
    let json = write(partial.path())?;
    io::write_json(partial.path().join("summary.json"), &json, "an image's summary")?;
    let target = out.join(stem);
    let partial = partial.keep();
    // A folder already there (an earlier run's, or another process's that renamed first) is moved
    // aside in one rename and removed after: removing it in place could race with a rename into it.
    let mut attempt = 0;
    while let Err(e) = std::fs::rename(&partial, &target) {
        attempt += 1;
        let occupied = matches!(e.kind(), std::io::ErrorKind::DirectoryNotEmpty | std::io::ErrorKind::AlreadyExists);
        if attempt > 10 || !occupied {
            let _ = std::fs::remove_dir_all(&partial);
            return Err(Error::io(&target, e));
        }
        let aside = out.join(format!(".old-{stem}-{}-{attempt}", std::process::id()));
        if std::fs::rename(&target, &aside).is_ok() {
            std::fs::remove_dir_all(&aside).map_err(|e| Error::io(&aside, e))?;
        }
    }
    Ok(json)
}

pub fn run(global: &GlobalArgs, a: ReconstructArgs) -> Result<()> {
    let start = Instant::now();
    let images = collect_images(&a.image)?;
    if a.mask.is_some() && images.len() != 1 {
        return Err(Error::InvalidArgument(format!("--mask goes with one image, got {}", images.len())));
    }
    let device = global.device()?;
    let model = a.model.locate()?;
    let reconstructor = Reconstructor::load(&model.path, &device)?;
    let load_ms = start.elapsed().as_secs_f64() * 1e3;
    let options = ReconstructOptions { category: a.category, templates: a.k, points: a.points, deform: !a.no_deform };
    let mut summaries = Vec::new();
    let mut failures: Vec<serde_json::Value> = Vec::new();
    for path in &images {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("image").to_string();
        let t = Instant::now();
        let outcome = write_image_folder(&a.out, &stem, |dir| {
            let (input, mask) = load_input(path, a.mask.as_deref())?;
            let result = reconstructor.reconstruct(&input, &options)?;
            let (mut json, _) = write_result(dir, &input, &result, &reconstructor, &default_view(), None)?;
            json["image"] = path.display().to_string().into();
            json["mask"] = serde_json::to_value(mask).map_err(|e| Error::serialization("the mask source", e))?;
            json["total_ms"] = (t.elapsed().as_secs_f64() * 1e3).into();
            Ok(json)
        });
        match outcome {
            Ok(json) => {
                let r = &json["reconstructions"][0]["template"];
                println!("{}: {} from template {}", path.display(), json["category"], r["id"]);
                summaries.push(json);
            }
            Err(e) => {
                eprintln!("error: {e}");
                failures.push(serde_json::json!({ "image": path.display().to_string(), "error": e.to_string() }));
            }
        }
    }
    // A run whose every image failed leaves the output folder as it was.
    if !summaries.is_empty() {
        let total = serde_json::json!({
            "model": model.path.display().to_string(),
            "model_source": model.source,
            "model_load_ms": load_ms,
            "images": summaries,
            "failed": failures,
            "seconds": start.elapsed().as_secs_f64(),
        });
        io::write_json(a.out.join("summary.json"), &total, "the reconstruction summary")?;
    }
    if let Some(first) = failures.first() {
        let first = first["error"].as_str().unwrap_or_default().to_string();
        return Err(Error::ItemsFailed { what: "images", failed: failures.len(), total: images.len(), first });
    }
    Ok(())
}
