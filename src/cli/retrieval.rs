//! `deformnet train-retrieval`, `index` and `retrieve`: the retrieval embedding, the shape
//! index and queries.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::ValueEnum;
use deformnet::data::batch::TemplatePool;
use deformnet::data::cache::ShapeCache;
use deformnet::data::{ShapeKey, ShapeRecord, Subset, summarize_skipped};
use deformnet::model::embedding::EmbeddingNetConfig;
use deformnet::progress::Progress;
use deformnet::render::R2N2_IMAGE_SIZE;
use deformnet::retrieval::augment::AugmentConfig;
use deformnet::retrieval::{Embedder, MetricLoss, RetrievalIndex, ViewSelection, ViewSet};
use deformnet::train::retrieval::{RetrievalTrainConfig, Session, Start, read_run_config, train_retrieval};
use deformnet::{Error, Result};

use super::GlobalArgs;
use super::args::{DatasetArgs, scan};
use super::progress::Bar;
use deformnet::data::spread;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossArg {
    /// Smoothed lifted structured loss (Song et al. 2016).
    Lifted,
    /// Batch-hard triplet loss.
    Triplet,
}

#[derive(Debug, clap::Args)]
pub struct TrainRetrievalArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Split file (`<subset> <category> <id>` lines); default 3D-R2N2's first 80% of each category for training.
    #[arg(long)]
    pub split_file: Option<PathBuf>,
    /// Network: `small`, `paper` or a JSON file of an EmbeddingNetConfig.
    #[arg(long, default_value = "small")]
    pub config: deformnet::model::NetworkChoice,
    /// Total steps of the run.
    #[arg(long, default_value_t = 3000)]
    pub steps: usize,
    /// New run folder.
    #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder up to --steps.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = LossArg::Lifted)]
    pub loss: LossArg,
    #[arg(long, default_value_t = 1.0)]
    pub margin: f64,
    /// Shapes per batch (P).
    #[arg(long, default_value_t = 16)]
    pub batch_shapes: usize,
    /// Views per shape in a batch (K).
    #[arg(long, default_value_t = 4)]
    pub views_per_shape: usize,
    /// Adam learning rate at step 0 (cosine decay to 0).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Recall@1 of held-out (test split) views every N steps.
    #[arg(long, default_value_t = 250)]
    pub eval_every: usize,
    #[arg(long, default_value_t = 500)]
    pub checkpoint_every: usize,
    /// Test shapes used for the periodic recall (spread over the categories).
    #[arg(long, default_value_t = 100)]
    pub heldout_shapes: usize,
    /// Stop (with a checkpoint, resumable) after this many minutes.
    #[arg(long)]
    pub max_minutes: Option<f64>,
    /// Train on the renderings as they are (no colour, light, background, crop or blur changes).
    #[arg(long)]
    pub no_augment: bool,
    /// Weight of an auxiliary category classifier's cross-entropy beside the metric loss
    /// (it keeps categories apart when the look changes); 0: the metric loss alone, as in the paper.
    #[arg(long, default_value_t = 0.5)]
    pub category_weight: f64,
    /// Chance that an augmented view is relit (its shading remapped by a random tone curve).
    #[arg(long, default_value_t = AugmentConfig::default().relight)]
    pub relight: f32,
    /// Only shapes this cache (`deformnet prepare`) holds: the embedding then learns the shapes
    /// that `train` can use as templates.
    #[arg(long)]
    pub cache: Option<PathBuf>,
}

fn load_views(records: &[&ShapeRecord], side: Option<u32>, bar: &Bar) -> ViewSet {
    let (views, skipped) = ViewSet::load(records, ViewSelection { side, ..ViewSelection::all() }, bar);
    for line in summarize_skipped(&skipped, 10) {
        eprintln!("skipped {line}");
    }
    views
}

/// The `records` that the cache in `dir` holds (all of them without a cache); the others are
/// reported as skipped.
fn keep_cached<'a>(records: Vec<&'a ShapeRecord>, dir: Option<&Path>) -> Result<Vec<&'a ShapeRecord>> {
    let Some(dir) = dir else {
        return Ok(records);
    };
    let cache = ShapeCache::open(dir)?;
    let (pool, skipped) = TemplatePool::cached(&records, &cache);
    for line in summarize_skipped(&skipped, 10) {
        eprintln!("skipped {line}");
    }
    let held: HashSet<&ShapeKey> = pool.keys().iter().collect();
    let kept: Vec<&ShapeRecord> = records.into_iter().filter(|r| held.contains(&r.key)).collect();
    if kept.is_empty() {
        return Err(Error::InvalidArgument(format!("none of the selected shapes is in the cache {}", dir.display())));
    }
    Ok(kept)
}

pub fn train(global: &GlobalArgs, a: TrainRetrievalArgs) -> Result<()> {
    let (run, start) = match (&a.resume, &a.out) {
        (Some(r), _) => (r.clone(), Start::Resume),
        (None, Some(o)) => (o.clone(), Start::Fresh),
        (None, None) => {
            return Err(Error::InvalidArgument("give a run folder to write or to resume".into()));
        }
    };
    let mut config = match start {
        Start::Resume => read_run_config(&run)?,
        Start::Fresh => {
            let mut net: EmbeddingNetConfig = a.config.resolve()?;
            if a.category_weight > 0.0 {
                net.categories = Some(net.categories.unwrap_or(deformnet::data::Category::ALL.len()));
            }
            let mut c = RetrievalTrainConfig::new(net, a.steps);
            c.category_weight = a.category_weight;
            c.loss = match a.loss {
                LossArg::Lifted => MetricLoss::LiftedStructured { margin: a.margin },
                LossArg::Triplet => MetricLoss::Triplet { margin: a.margin },
            };
            c.shapes_per_batch = a.batch_shapes;
            c.views_per_shape = a.views_per_shape;
            c.learning_rate = a.lr;
            c.seed = a.seed;
            c.eval_every = a.eval_every;
            c.checkpoint_every = a.checkpoint_every;
            c.augment.relight = a.relight;
            if a.no_augment {
                c.augment = AugmentConfig::none();
            }
            c
        }
    };
    config.steps = a.steps;
    let bar = Bar::new();
    let (index, split) = scan(&a.dataset, a.split_file.as_deref(), &bar)?;
    // Training views are kept at 1.5x the input side: room for the crop, a fraction of the memory.
    let side = (config.net.input_size() as u32 * 3 / 2).min(R2N2_IMAGE_SIZE);
    let train_records = keep_cached(split.select(&index, Subset::Train), a.cache.as_deref())?;
    let train_views = load_views(&train_records, Some(side), &bar);
    let heldout = load_views(&spread(split.select(&index, Subset::Test), a.heldout_shapes), Some(side), &bar);
    println!(
        "training on {} shapes ({} views), recall on {} held-out shapes; run {}",
        train_views.len(),
        train_views.view_count(),
        heldout.len(),
        run.display()
    );
    let device = global.device()?;
    let session = Session { start, max_steps: None, max_seconds: a.max_minutes.map(|m| m * 60.0) };
    let t = Instant::now();
    let heldout = (!heldout.is_empty()).then_some(&heldout);
    let state = train_retrieval(&train_views, heldout, &config, &run, session, &device, &bar)?;
    let loss = state.recent_loss.map_or_else(|| "-".to_string(), |l| format!("{l:.4}"));
    println!("{} steps in {:.1} s, loss {loss}", state.step, t.elapsed().as_secs_f64());
    for r in &state.recalls {
        println!("  step {:>6}: held-out recall@1 {:.3}, @5 {:.3}", r.step, r.recall_at_1, r.recall_at_5);
    }
    Ok(())
}

#[derive(Debug, clap::Args)]
pub struct IndexArgs {
    /// Run folder of `train-retrieval` (the index is written there unless --out is given).
    #[arg(long)]
    pub checkpoint: PathBuf,
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Which shapes.
    #[arg(long, value_enum, default_value_t = SplitArg::Train, ignore_case = true)]
    pub split: SplitArg,
    #[arg(long)]
    pub split_file: Option<PathBuf>,
    /// Folder for the index files (default: the checkpoint folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only shapes this cache (`deformnet prepare`) holds, so that every retrieved template can
    /// be read by `train`.
    #[arg(long)]
    pub cache: Option<PathBuf>,
}

/// The shapes `index` embeds: one subset of the split, or all of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    Train,
    #[value(alias = "valid", alias = "validation")]
    Val,
    Test,
    /// Every shape, whatever its subset.
    All,
}

impl SplitArg {
    fn subset(self) -> Option<Subset> {
        match self {
            SplitArg::Train => Some(Subset::Train),
            SplitArg::Val => Some(Subset::Val),
            SplitArg::Test => Some(Subset::Test),
            SplitArg::All => None,
        }
    }
}

/// Embeds every view of `records` and builds the index of their shapes.
fn build_index(embedder: &Embedder, records: &[&ShapeRecord], bar: &Bar) -> Result<RetrievalIndex> {
    let views = load_views(records, None, bar);
    let mut shapes = Vec::with_capacity(views.len());
    bar.start("embed", views.len() as u64);
    for i in 0..views.len() {
        shapes.push((views.shapes()[i].clone(), embedder.embed_rgba(views.views(i))?));
        bar.advance(1);
    }
    bar.finish();
    RetrievalIndex::from_view_embeddings(embedder.config().clone(), shapes)
}

pub fn index(global: &GlobalArgs, a: IndexArgs) -> Result<()> {
    let device = global.device()?;
    let embedder = Embedder::load(&a.checkpoint, &device)?;
    let bar = Bar::new();
    let (shapes, split) = scan(&a.dataset, a.split_file.as_deref(), &bar)?;
    let records: Vec<&ShapeRecord> = match a.split.subset() {
        None => shapes.records().iter().collect(),
        Some(subset) => split.select(&shapes, subset),
    };
    let records = keep_cached(records, a.cache.as_deref())?;
    let t = Instant::now();
    let index = build_index(&embedder, &records, &bar)?;
    let out = a.out.unwrap_or(a.checkpoint);
    index.save(&out)?;
    println!(
        "indexed {} shapes ({}) in {:.1} s into {}",
        index.len(),
        a.split.subset().map_or("all", Subset::name),
        t.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

#[derive(Debug, clap::Args)]
pub struct RetrieveArgs {
    /// Folder with the index and the embedding network (a `train-retrieval` run after `index`).
    /// Default: the model bundle of `--model` (which holds both).
    #[arg(long, conflicts_with = "model")]
    pub index: Option<PathBuf>,
    #[command(flatten)]
    pub model: super::model::ModelArg,
    /// Query image (any size; RGBA renders are composited on white).
    #[arg(long)]
    pub image: PathBuf,
    /// Only shapes of this category; default: the majority category of the top k.
    #[arg(long)]
    pub category: Option<deformnet::data::Category>,
    #[arg(long, default_value_t = 5)]
    pub k: usize,
}

pub fn retrieve(global: &GlobalArgs, a: RetrieveArgs) -> Result<()> {
    let device = global.device()?;
    let folder = match &a.index {
        Some(run) => run.clone(),
        None => a.model.locate()?.path,
    };
    let index = RetrievalIndex::load(&folder)?;
    let embedder = Embedder::load(&folder, &device)?;
    if embedder.config() != index.config() {
        return Err(Error::format(RetrievalIndex::meta_path(&folder), "the index was built with another network"));
    }
    let (embedding, warning) = embedder.embed_file(&a.image)?;
    let r = index.query(&embedding, a.category, a.k)?;
    let hits: Vec<serde_json::Value> = r
        .hits
        .iter()
        .map(|h| {
            serde_json::json!({
                "synset": h.key.category.synset(),
                "category": h.key.category.name(),
                "id": h.key.id,
                "distance": h.distance,
            })
        })
        .collect();
    let json = serde_json::json!({
        "image": a.image.display().to_string(),
        "category": r.category.name(),
        "category_given": a.category.is_some(),
        "hits": hits,
        "warning": warning,
    });
    println!("{}", serde_json::to_string_pretty(&json).map_err(|e| Error::serialization("the retrieved shapes", e))?);
    Ok(())
}

#[derive(Debug, clap::Args)]
pub struct EvalRetrievalArgs {
    /// Folder with the train index and the embedding network.
    #[arg(long)]
    pub index: PathBuf,
    #[command(flatten)]
    pub dataset: DatasetArgs,
    #[arg(long)]
    pub split_file: Option<PathBuf>,
    /// Test shapes evaluated (spread over the categories).
    #[arg(long, default_value_t = usize::MAX)]
    pub max_test_shapes: usize,
    /// Views per test shape re-rendered in another look.
    #[arg(long, default_value_t = 2)]
    pub look_views: usize,
    /// Surface samples per shape for the Chamfer distances.
    #[arg(long, default_value_t = 2048)]
    pub points: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

pub fn eval(global: &GlobalArgs, a: EvalRetrievalArgs) -> Result<()> {
    use deformnet::eval::retrieval::{RetrievalEvalOptions, evaluate_retrieval};
    let device = global.device()?;
    let index = RetrievalIndex::load(&a.index)?;
    let embedder = Embedder::load(&a.index, &device)?;
    let bar = Bar::new();
    let (shapes, split) = scan(&a.dataset, a.split_file.as_deref(), &bar)?;
    let test = spread(split.select(&shapes, Subset::Test), a.max_test_shapes);
    let all: Vec<&ShapeRecord> = shapes.records().iter().collect();
    let options = RetrievalEvalOptions { look_views: a.look_views, points: a.points, seed: a.seed };
    let t = Instant::now();
    let report = evaluate_retrieval(&embedder, &index, &test, &all, &options, &bar)?;
    let eval_s = t.elapsed().as_secs_f64();
    let speed = speed(&embedder, &test)?;
    let json = serde_json::json!({ "report": report, "speed": speed, "eval_seconds": eval_s });
    println!("{}", serde_json::to_string_pretty(&json).map_err(|e| Error::serialization("the retrieval figures", e))?);
    Ok(())
}

/// Milliseconds per 137 x 137 image embedded one at a time (file decode included) and per
/// top-5 query on an index of 20,000 random unit keys.
fn speed(embedder: &Embedder, test: &[&ShapeRecord]) -> Result<serde_json::Value> {
    use rand::{Rng, SeedableRng};
    let files: Vec<PathBuf> =
        test.iter().filter_map(|r| r.renderings.as_ref().and_then(|s| s.image_path(0))).take(50).collect();
    let mut embed_ms = f64::NAN;
    if let Some(first) = files.first() {
        embedder.embed_file(first)?; // warm-up
        let t = Instant::now();
        for f in &files {
            embedder.embed_file(f)?;
        }
        embed_ms = t.elapsed().as_secs_f64() * 1e3 / files.len() as f64;
    }
    let dim = embedder.config().dim;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let cats = deformnet::data::Category::ALL;
    let shapes: Vec<_> = (0..20_000)
        .map(|i| {
            let v: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            (deformnet::data::ShapeKey::new(cats[i % 5], format!("s{i}")), v)
        })
        .collect();
    let big = RetrievalIndex::from_view_embeddings(embedder.config().clone(), shapes)?;
    let queries: Vec<Vec<f32>> = (0..200).map(|_| (0..dim).map(|_| rng.random_range(-1.0f32..1.0)).collect()).collect();
    big.query(&queries[0], None, 5)?;
    let t = Instant::now();
    for q in &queries {
        big.query(q, None, 5)?;
    }
    let query_ms = t.elapsed().as_secs_f64() * 1e3 / queries.len() as f64;
    Ok(serde_json::json!({
        "embed_one_137px_image_ms": embed_ms,
        "images_timed": files.len(),
        "top5_query_20000_shapes_ms": query_ms,
        "threads": rayon::current_num_threads(),
    }))
}
