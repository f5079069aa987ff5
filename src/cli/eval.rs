//! `deformnet eval`: the paper's Table 1 for a trained run on a dataset's test split, as
//! `results.json` and `report.md`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use deformnet::data::batch::{DatasetConfig, ImageConfig, ShapeViewDataset, TemplatePool, TemplateSampler};
use deformnet::data::cache::ShapeCache;
use deformnet::data::{ShapeRecord, Subset};
use deformnet::eval::figures::{GridRow, Panel, visual_grid};
use deformnet::eval::reconstruction::GridItem;
use deformnet::eval::{EvalModels, EvalOptions, evaluate_reconstruction, table_markdown};
use deformnet::progress::Progress;
use deformnet::retrieval::{Embedder, RetrievalIndex};
use deformnet::train::deformnet::{DeformTrainConfig, PointLoss, TemplateChoice, load_trained};
use deformnet::{Error, Result};

use super::GlobalArgs;
use super::prepare::DatasetArgs;
use super::progress::Bar;
use super::retrieval::{scan, spread};

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A `deformnet train` run (its best checkpoint, else its newest).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// A run trained with `--no-retrieval`, for the No Rtrv column.
    #[arg(long)]
    pub no_retrieval_checkpoint: Option<PathBuf>,
    /// Ablation variants for Table 2, as NAME=RUN (e.g. "no skips=runs/noskip"), each on the same
    /// retrieved templates as the main run.
    #[arg(long, value_parser = parse_variant)]
    pub variant: Vec<(String, PathBuf)>,
    /// A run trained with `--loss emd`, for Table 3 (CD-trained vs EMD-trained), on the same
    /// retrieved templates as the main run.
    #[arg(long)]
    pub emd_checkpoint: Option<PathBuf>,
    /// The retrieval run (embedding and train index); default: the one the run was trained with.
    #[arg(long)]
    pub retrieval: Option<PathBuf>,
    #[command(flatten)]
    pub dataset: DatasetArgs,
    #[arg(long)]
    pub cache: PathBuf,
    #[arg(long)]
    pub split_file: Option<PathBuf>,
    /// Output folder for results.json and report.md.
    #[arg(long)]
    pub out: PathBuf,
    /// At most this many test shapes (spread over the categories), for quick runs.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Views evaluated per test shape.
    #[arg(long, default_value_t = 5)]
    pub views: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn parse_variant(s: &str) -> std::result::Result<(String, PathBuf), String> {
    let (name, run) = s.split_once('=').ok_or_else(|| format!("expected NAME=RUN, got {s:?}"))?;
    Ok((name.trim().to_string(), PathBuf::from(run)))
}

fn retrieval_run(a: &EvalArgs, templates: &TemplateChoice) -> Result<PathBuf> {
    match (&a.retrieval, templates) {
        (Some(r), _) => Ok(r.clone()),
        (None, TemplateChoice::Retrieval { index, .. }) => Ok(PathBuf::from(index)),
        (None, TemplateChoice::RandomSameCategory) => Err(Error::InvalidArgument(format!(
            "{} was trained without retrieval: give the retrieval run to evaluate with",
            a.checkpoint.display()
        ))),
    }
}

pub fn run(global: &GlobalArgs, a: EvalArgs) -> Result<()> {
    let device = global.device()?;
    let (model, config, step) = load_trained(&a.checkpoint, None, &device)?;
    let no_retrieval = a.no_retrieval_checkpoint.as_deref().map(|r| load_trained(r, None, &device)).transpose()?;
    if let Some((_, c, _)) = &no_retrieval
        && c.model.image_size() != config.model.image_size()
    {
        return Err(Error::InvalidArgument("the two runs take images of different sizes".into()));
    }
    // Every compared model reads the same preprocessed images: their input sizes must agree.
    let same_input = |run: &Path, c: &DeformTrainConfig| {
        if c.model.image_size() == config.model.image_size() {
            Ok(())
        } else {
            Err(Error::InvalidArgument(format!(
                "{} takes {} px images, {} takes {} px",
                run.display(),
                c.model.image_size(),
                a.checkpoint.display(),
                config.model.image_size()
            )))
        }
    };
    let variants: Vec<(String, deformnet::model::DeformNet, u64)> = a
        .variant
        .iter()
        .map(|(n, r)| {
            let (m, c, s) = load_trained(r, None, &device)?;
            same_input(r, &c)?;
            Ok((n.clone(), m, s))
        })
        .collect::<Result<_>>()?;
    let emd_trained = match &a.emd_checkpoint {
        None => None,
        Some(r) => {
            let (m, c, s) = load_trained(r, None, &device)?;
            same_input(r, &c)?;
            if c.loss != PointLoss::EmdCorrespondence || config.loss != PointLoss::Chamfer {
                return Err(Error::InvalidArgument(format!(
                    "Table 3 compares a Chamfer-trained run with an EMD-trained one: {} was trained with {:?}, {} with {:?}",
                    a.checkpoint.display(),
                    config.loss,
                    r.display(),
                    c.loss
                )));
            }
            Some((m, c, s))
        }
    };
    let retrieval = retrieval_run(&a, &config.templates)?;
    let index = RetrievalIndex::load(&retrieval)?;
    let embedder = Embedder::load(&retrieval, &device)?;

    let bar = Arc::new(Bar::new());
    let (shapes, split) = scan(&a.dataset, a.split_file.as_deref(), bar.as_ref())?;
    let cache = ShapeCache::open(&a.cache)?;
    let train = split.select(&shapes, Subset::Train);
    let test = spread(split.select(&shapes, Subset::Test), a.limit.unwrap_or(usize::MAX));
    let (pool, _) = TemplatePool::cached(&train, &cache);
    let image = ImageConfig { size: config.model.image_size() as u32, ..ImageConfig::default() };
    let progress: Arc<dyn Progress + Send + Sync> = bar.clone();
    let factory = |sampler: Box<dyn TemplateSampler>, seed: u64| -> Result<ShapeViewDataset> {
        let data = DatasetConfig { image, dense_targets: false, seed };
        let records: Vec<&ShapeRecord> = test.clone();
        Ok(ShapeViewDataset::new(&records, cache.clone(), pool.clone(), sampler, data, progress.clone())?.0)
    };
    let models = EvalModels {
        model: &model,
        no_retrieval: no_retrieval.as_ref().map(|(m, _, _)| m),
        variants: variants.iter().map(|(n, m, _)| (n.clone(), m)).collect(),
        emd_trained: emd_trained.as_ref().map(|(m, _, _)| m),
        embedder: &embedder,
        index: &index,
    };
    let options = EvalOptions { rounds: a.views, seed: a.seed, ..EvalOptions::default() };
    let t = Instant::now();
    let results = evaluate_reconstruction(&models, &factory, &options, &device, bar.as_ref())?;
    let seconds = t.elapsed().as_secs_f64();

    let command: Vec<String> = std::env::args().collect();
    let header = serde_json::json!({
        "dataset": a.dataset.roots().present(),
        "split": "test",
        "test_shapes": test.len(),
        "views_per_shape": a.views,
        "images": results.items.len(),
        "checkpoint": a.checkpoint.display().to_string(),
        "checkpoint_step": step,
        "no_retrieval_checkpoint": a.no_retrieval_checkpoint.as_ref().map(|p| p.display().to_string()),
        "no_retrieval_step": no_retrieval.as_ref().map(|(_, _, s)| s),
        "emd_checkpoint": a.emd_checkpoint.as_ref().map(|p| p.display().to_string()),
        "emd_step": emd_trained.as_ref().map(|(_, _, s)| s),
        "variants": a.variant.iter().zip(&variants).map(|((n, r), (_, _, s))| serde_json::json!({"name": n, "run": r.display().to_string(), "step": s})).collect::<Vec<_>>(),
        "retrieval": retrieval.display().to_string(),
        "seconds": seconds,
        "command": command.join(" "),
    });
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let json =
        serde_json::json!({ "run": header, "rows": results.rows, "dense": results.dense, "items": results.items });
    write(&a.out.join("results.json"), &serde_json::to_string_pretty(&json).unwrap_or_default())?;
    let table = |name: &str| -> Vec<deformnet::eval::ResultRow> {
        results.rows.iter().filter(|r| r.table == name).cloned().collect()
    };
    let images = results.items.iter().filter(|i| i.method == "Ours").count();
    let sparse_points = cache.config().sparse_points;
    let mut md = format!(
        "# Evaluation\n\n{} test shapes x {} views ({images} images) of `{}`, split test; model `{}` at step {step}{}; \
         retrieval `{}`. Metrics under the hemisphere normalization of the ground truth, {sparse_points} points: CD (squared \
         distances, mean per cloud, both directions summed), exact EMD (mean matched distance), F-score at 1% and 2% \
         of the box diagonal. Category rows are means over images, the mean row the mean of the categories. \
         Made by `{}` in {seconds:.0} s.\n\n## Table 1: Ours, Rtrv (the retrieved template undeformed), No Rtrv\n\n{}",
        test.len(),
        a.views,
        header["dataset"],
        a.checkpoint.display(),
        a.no_retrieval_checkpoint.as_ref().map_or(String::new(), |p| format!(", No Rtrv model `{}`", p.display())),
        retrieval.display(),
        header["command"].as_str().unwrap_or_default(),
        table_markdown(&table("table1"), "Rtrv")
    );
    if !variants.is_empty() {
        let runs: Vec<String> = a
            .variant
            .iter()
            .zip(&variants)
            .map(|((n, r), (_, _, s))| format!("{n}: `{}` at step {s}", r.display()))
            .collect();
        md += &format!(
            "\n## Table 2: ablation ({}), all on the same retrieved templates\n\n{}",
            runs.join("; "),
            table_markdown(&table("table2"), "Ours")
        );
    }
    if let (Some(run), Some((_, _, s))) = (&a.emd_checkpoint, &emd_trained) {
        md += &format!(
            "\n## Table 3: CD-trained (Ours, `{}` at step {step}) vs EMD-trained (`{}` at step {s}), on both metrics, \
             on the same retrieved templates\n\n{}",
            a.checkpoint.display(),
            run.display(),
            table_markdown(&table("table3"), "Ours")
        );
    }
    if !results.dense.is_empty() {
        let ours = table("table1");
        let sparse = |c: &str| ours.iter().find(|r| r.method == "Ours" && r.category == c).map(|r| r.cd);
        md += &format!(
            "\n## Dense output\n\nThe model, trained on {sparse_points} points, deforms the template's {} dense samples \
             by the same lattice offsets; CD against the truth's dense samples (first view of each test shape; the \
             {sparse_points}-point column is over all views). F-scores at 1% of the box diagonal.\n\n{}",
            results.dense[0].points,
            deformnet::eval::dense_markdown(&results.dense, sparse_points, &sparse)
        );
    }
    md += &figures(&a, &results.items)?;
    // The grid images' inputs, read once for the three grids.
    let grid_inputs = inputs(&results.grid)?;
    md += &grid(&a, &results.grid, &grid_inputs, sparse_points)?;
    md += &meshes(&a, &results.grid, &grid_inputs, &shapes)?;
    write(&a.out.join("report.md"), &md)?;
    println!("{md}");
    println!("wrote {} and report.md in {seconds:.1} s", a.out.join("results.json").display());
    Ok(())
}

/// The sensitivity scatter and the training curves as PNGs beside the report; their Markdown.
fn figures(a: &EvalArgs, items: &[deformnet::eval::reconstruction::ItemResult]) -> Result<String> {
    use deformnet::eval::figures::{ChartText, Series, line_chart, scatter_with_diagonal};
    use deformnet::eval::{RANDOM_TEMPLATE, paired_cd};
    let mut md = String::from("\n## Figures\n");
    let random = paired_cd(items, RANDOM_TEMPLATE, "No Rtrv");
    let retrieved = paired_cd(items, "Rtrv", "Ours");
    let text = ChartText { title: "Sensitivity to the template", x: "CD(template, truth)", y: "CD(output, truth)" };
    let series = [
        Series { label: "No Rtrv, random template", points: &random },
        Series { label: "Ours, retrieved template", points: &retrieved },
    ];
    let (img, top) = scatter_with_diagonal(&series, &text, 560)?;
    super::reconstruct::write_png(&a.out.join("sensitivity.png"), &img)?;
    md += &format!(
        "\n![sensitivity](sensitivity.png)\n\nSensitivity to the template: each dot one image, x = CD(template, truth), \
         y = CD(output, truth), both axes 0 to {top:.3}: No Rtrv on a random template ({} images) and Ours on the \
         retrieved template ({} images). Below the diagonal the deformation helped.\n",
        random.len(),
        retrieved.len()
    );
    let log = a.checkpoint.join("metrics.jsonl");
    if let Ok(text) = std::fs::read_to_string(&log) {
        let rows: Vec<serde_json::Value> = text.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
        let series = |kind: &str, field: &str| -> Vec<(f64, f64)> {
            rows.iter()
                .filter(|r| r["kind"] == kind)
                .filter_map(|r| Some((r["step"].as_f64()?, r[field].as_f64()?)))
                .collect()
        };
        let (train, val, template) =
            (series("train", "chamfer"), series("validation", "chamfer"), series("validation", "template_chamfer"));
        let text = ChartText { title: "Training", x: "step", y: "Chamfer distance" };
        let series = [
            Series { label: "train (Chamfer term, mean of each log interval)", points: &train },
            Series { label: "validation, output", points: &val },
            Series { label: "validation, undeformed template", points: &template },
        ];
        let img = line_chart(&series, &text, (720, 400))?;
        super::reconstruct::write_png(&a.out.join("training_curves.png"), &img)?;
        md += &format!(
            "\n![training curves](training_curves.png)\n\nTraining curves of `{}` (the Chamfer distance in the cache's \
             frame, not the evaluation's).\n",
            log.display()
        );
    }
    Ok(md)
}

/// The inputs of the grid's images, composited on white.
fn inputs(items: &[GridItem]) -> Result<Vec<image::RgbaImage>> {
    items
        .iter()
        .map(|g| {
            let rgba = deformnet::io::load_image_rgba(&g.image)?;
            Ok(image::DynamicImage::ImageRgb8(deformnet::io::composite(&rgba, [255; 3])).to_rgba8())
        })
        .collect()
}

fn names(items: &[GridItem]) -> String {
    items.iter().map(|g| format!("{} {}", g.category.name(), g.target.id)).collect::<Vec<_>>().join("; ")
}

/// The visual grid and, when the dense clouds were kept, the dense grid: PNGs and Markdown.
fn grid(a: &EvalArgs, items: &[GridItem], images: &[image::RgbaImage], sparse_points: usize) -> Result<String> {
    if items.is_empty() {
        return Ok(String::new());
    }
    let rows: Vec<GridRow> = items
        .iter()
        .zip(images)
        .map(|(g, img)| GridRow {
            input: img,
            view: g.view,
            panels: [Panel::Cloud(&g.template), Panel::Cloud(&g.output), Panel::Cloud(&g.truth)],
        })
        .collect();
    super::reconstruct::write_png(&a.out.join("visual_grid.png"), &visual_grid(&rows, 192)?)?;
    let mut md = format!(
        "\n![visual grid](visual_grid.png)\n\nVisual grid, one row per image ({}): the input, the retrieved template \
         (blue), Ours (orange), the ground truth (green), {sparse_points} points each, seen from the input's camera.\n",
        names(items)
    );
    let dense: Vec<(&GridItem, &image::RgbaImage)> =
        items.iter().zip(images).filter(|(g, _)| g.dense.is_some()).collect();
    let rows: Vec<GridRow> = dense
        .iter()
        .filter_map(|(g, img)| {
            let d = g.dense.as_ref()?;
            Some(GridRow {
                input: img,
                view: g.view,
                panels: [Panel::Cloud(&d.template), Panel::Cloud(&d.output), Panel::Cloud(&d.truth)],
            })
        })
        .collect();
    if let Some(points) = dense.first().and_then(|(g, _)| g.dense.as_ref()).map(|d| d.output.len()) {
        super::reconstruct::write_png(&a.out.join("dense_output.png"), &visual_grid(&rows, 256)?)?;
        md += &format!(
            "\n![dense output](dense_output.png)\n\nDense output, the same images: the template's {points} dense \
             samples (blue), moved by the lattice offsets the model predicted for its {sparse_points} points (orange), and the \
             truth's {points} samples (green).\n"
        );
    }
    Ok(md)
}

/// The template meshes deformed by each grid image's offsets: OBJ files under `meshes/` and a
/// grid of input, template mesh, deformed mesh and the truth's mesh.
fn meshes(
    a: &EvalArgs,
    items: &[GridItem],
    images: &[image::RgbaImage],
    shapes: &deformnet::data::ShapeIndex,
) -> Result<String> {
    let mut rows = Vec::new();
    let dir = a.out.join("meshes");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    for (g, img) in items.iter().zip(images) {
        let (Some(template), Some(truth)) = (shapes.get(&g.template_key), shapes.get(&g.target)) else { continue };
        let mesh = template.read_mesh()?;
        let deformed = g.lattice.deform_mesh(&mesh, &g.offsets)?;
        let name = format!("{}-{}", g.category.name(), g.target.id);
        deformnet::io::write_obj(dir.join(format!("{name}.obj")), &deformed)?;
        rows.push((g, img, mesh, deformed, truth.read_mesh()?));
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    let grid_rows: Vec<GridRow> = rows
        .iter()
        .map(|(g, img, m, d, t)| GridRow {
            input: img,
            view: g.view,
            panels: [Panel::Mesh(m), Panel::Mesh(d), Panel::Mesh(t)],
        })
        .collect();
    super::reconstruct::write_png(&a.out.join("mesh_output.png"), &visual_grid(&grid_rows, 192)?)?;
    Ok(format!(
        "\n![mesh output](mesh_output.png)\n\nMesh output, the same images: the retrieved template's mesh (blue), its \
         vertices moved by the same FFD (orange, written to `meshes/CATEGORY-TARGET.obj`), and the truth's mesh \
         (green).\n"
    ))
}

fn write(path: &Path, text: &str) -> Result<()> {
    deformnet::io::write_atomic_bytes(path, text.as_bytes())
}
