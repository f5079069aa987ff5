//! An evaluation's report: `results.json` (a typed [`ResultsFile`]), `report.md` with its
//! tables, and the figures, meshes and grids beside it.

mod sections;

use std::path::{Path, PathBuf};

use image::RgbaImage;
use serde::{Deserialize, Serialize};

use super::dense::{DenseRow, dense_markdown};
use super::reconstruction::{EvalResults, GridItem};
use super::results::{ItemResult, Method, ResultRow, RowCategory, Table};
use super::tables::table_markdown;
use crate::data::{ShapeIndex, Subset};
use crate::geometry::TriMesh;
use crate::{Error, Result};

/// An ablation variant as `results.json` records it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VariantRun {
    /// The variant's name.
    pub name: String,
    /// The variant's run.
    pub run: PathBuf,
    /// The step of the checkpoint evaluated.
    pub step: u64,
}

/// What an evaluation compared, on which data, and how it was made: `results.json`'s `run`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunHeader {
    /// The dataset's roots, each with its name ("ShapeNetCore", ...).
    pub dataset: Vec<(String, PathBuf)>,
    /// The split evaluated (the test split).
    pub split: Subset,
    /// Test shapes evaluated.
    pub test_shapes: usize,
    /// Views evaluated per test shape.
    pub views_per_shape: usize,
    /// Measured clouds, over every method.
    pub images: usize,
    /// Ours' run.
    pub checkpoint: PathBuf,
    /// The step of Ours' checkpoint.
    pub checkpoint_step: u64,
    /// The No Rtrv run, if any.
    pub no_retrieval_checkpoint: Option<PathBuf>,
    /// The step of the No Rtrv checkpoint.
    pub no_retrieval_step: Option<u64>,
    /// The EMD-trained run (Table 3), if any.
    pub emd_checkpoint: Option<PathBuf>,
    /// The step of the EMD-trained checkpoint.
    pub emd_step: Option<u64>,
    /// The ablation variants (Table 2).
    pub variants: Vec<VariantRun>,
    /// The retrieval run that drew the templates.
    pub retrieval: PathBuf,
    /// Wall time of the evaluation, in seconds.
    pub seconds: f64,
    /// How the evaluation was asked for (the command line).
    pub command: String,
}

/// The content of `results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultsFile {
    /// What was compared, on which data.
    pub run: RunHeader,
    /// The tables' rows, per table, method and category.
    pub rows: Vec<ResultRow>,
    /// Ours and Rtrv on the dense samples (absent from files older than the dense table).
    #[serde(default)]
    pub dense: Vec<DenseRow>,
    /// Every measured image's metrics.
    pub items: Vec<ItemResult>,
}

impl ResultsFile {
    /// The file's name in a report folder.
    pub const FILE: &'static str = "results.json";

    /// Reads a `results.json`.
    ///
    /// # Errors
    /// The file cannot be read or is not a results file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        crate::io::read_json(path, "an evaluation's results.json")
    }

    /// The rows of `table`, in order.
    pub fn table(&self, table: Table) -> Vec<ResultRow> {
        self.rows.iter().filter(|r| r.table == table).cloned().collect()
    }
}

/// A grid image's template mesh, that mesh deformed by the image's offsets, and the truth's.
#[derive(Debug, Clone, PartialEq)]
pub struct GridMeshes {
    /// Index in [`EvalReport::grid`].
    pub item: usize,
    /// `CATEGORY-TARGET`, the deformed mesh's file stem.
    pub name: String,
    /// The template's mesh, undeformed.
    pub template: TriMesh,
    /// The template's mesh, deformed by the image's offsets.
    pub deformed: TriMesh,
    /// The ground truth's mesh.
    pub truth: TriMesh,
}

/// `(step, value)` series of the evaluated run's metrics log.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingCurves {
    /// The metrics log read.
    pub log: PathBuf,
    /// The Chamfer term of the training loss, per log interval.
    pub train: Vec<(f64, f64)>,
    /// The deformed template's validation Chamfer, per validation.
    pub validation: Vec<(f64, f64)>,
    /// The undeformed template's validation Chamfer.
    pub template: Vec<(f64, f64)>,
}

impl TrainingCurves {
    /// The curves of `run`'s `metrics.jsonl`, if it has a readable one.
    pub fn read(run: &Path) -> Option<Self> {
        use crate::train::deformnet::DeformFigures;
        use crate::train::run_dir::{METRICS_FILE, MetricsRecord};
        let records = crate::train::MetricsLog::read::<DeformFigures, crate::train::Validation>(run).ok()?;
        let (mut train, mut validation, mut template) = (Vec::new(), Vec::new(), Vec::new());
        for r in records {
            match r {
                MetricsRecord::Train { step, figures, .. } => train.push((step as f64, figures.chamfer)),
                MetricsRecord::Validation { step, validation: v } => {
                    validation.push((step as f64, v.chamfer));
                    template.push((step as f64, v.template_chamfer));
                }
            }
        }
        Some(TrainingCurves { train, validation, template, log: run.join(METRICS_FILE) })
    }
}

/// Everything an evaluation's report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// What `results.json` holds.
    pub results: ResultsFile,
    /// Points per cloud of the tables (the cache's sparse samples).
    pub sparse_points: usize,
    /// The visual grid's images (first of each category), with their dense clouds.
    pub grid: Vec<GridItem>,
    /// The grid images' inputs, composited on white.
    pub grid_inputs: Vec<RgbaImage>,
    /// The grid images whose template and truth meshes the dataset holds.
    pub meshes: Vec<GridMeshes>,
    /// The evaluated run's training curves, if its metrics log is readable.
    pub training: Option<TrainingCurves>,
}

impl EvalReport {
    /// The report of `results`: reads the grid's input images and meshes (from `shapes`) and
    /// the evaluated run's training curves.
    ///
    /// # Errors
    /// A grid image or mesh that cannot be read, or offsets that do not fit the lattice.
    pub fn new(header: RunHeader, results: EvalResults, sparse_points: usize, shapes: &ShapeIndex) -> Result<Self> {
        let EvalResults { rows, items, dense, grid } = results;
        let grid_inputs = grid
            .iter()
            .map(|g| {
                let rgba = crate::io::load_image_rgba(&g.image)?;
                Ok(image::DynamicImage::ImageRgb8(crate::io::composite(&rgba, [255; 3])).to_rgba8())
            })
            .collect::<Result<_>>()?;
        let mut meshes = Vec::new();
        for (i, g) in grid.iter().enumerate() {
            let (Some(template), Some(truth)) = (shapes.get(&g.template_key), shapes.get(&g.target)) else { continue };
            let mesh = template.read_mesh()?;
            let deformed = g.lattice.deform_mesh(&mesh, &g.offsets)?;
            let name = format!("{}-{}", g.category.name(), g.target.id);
            meshes.push(GridMeshes { item: i, name, template: mesh, deformed, truth: truth.read_mesh()? });
        }
        let training = TrainingCurves::read(&header.checkpoint);
        let results = ResultsFile { run: header, rows, dense, items };
        Ok(EvalReport { results, sparse_points, grid, grid_inputs, meshes, training })
    }

    /// Writes `results.json`, the figures, grids and deformed meshes, and `report.md` into
    /// `out` (created if needed); returns the Markdown of `report.md`.
    ///
    /// # Errors
    /// A file that cannot be written, or values JSON cannot hold.
    pub fn write(&self, out: &Path) -> Result<String> {
        std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
        // Through a `Value`, whose maps are sorted: the file's keys keep their order.
        let json =
            serde_json::to_value(&self.results).map_err(|e| Error::serialization("the evaluation results", e))?;
        crate::io::write_json(out.join(ResultsFile::FILE), &json, "the evaluation results")?;
        let mut md = self.tables_markdown()?;
        md += &sections::figures(self, out)?;
        md += &sections::grids(self, out)?;
        md += &sections::meshes(self, out)?;
        crate::io::write_atomic_bytes(out.join("report.md"), md.as_bytes())?;
        Ok(md)
    }

    /// The report's opening paragraph and its tables.
    fn tables_markdown(&self) -> Result<String> {
        let mut md = self.intro()?;
        let run = &self.results.run;
        md += &table_markdown(&self.results.table(Table::Table1), &Method::Rtrv);
        if !run.variants.is_empty() {
            let runs: Vec<String> =
                run.variants.iter().map(|v| format!("{}: `{}` at step {}", v.name, v.run.display(), v.step)).collect();
            md += &format!(
                "\n## Table 2: ablation ({}), all on the same retrieved templates\n\n{}",
                runs.join("; "),
                table_markdown(&self.results.table(Table::Table2), &Method::Ours)
            );
        }
        if let (Some(emd), Some(s)) = (&run.emd_checkpoint, run.emd_step) {
            md += &format!(
                "\n## Table 3: CD-trained (Ours, `{}` at step {}) vs EMD-trained (`{}` at step {s}), on both metrics, \
                 on the same retrieved templates\n\n{}",
                run.checkpoint.display(),
                run.checkpoint_step,
                emd.display(),
                table_markdown(&self.results.table(Table::Table3), &Method::Ours)
            );
        }
        md += &self.dense_section();
        Ok(md)
    }

    fn intro(&self) -> Result<String> {
        let run = &self.results.run;
        let images = self.results.items.iter().filter(|i| i.method == Method::Ours).count();
        let dataset =
            serde_json::to_string(&run.dataset).map_err(|e| Error::serialization("the dataset's roots", e))?;
        let no_retrieval = run
            .no_retrieval_checkpoint
            .as_ref()
            .map_or(String::new(), |p| format!(", No Rtrv model `{}`", p.display()));
        Ok(format!(
            "# Evaluation\n\n{} test shapes x {} views ({images} images) of `{dataset}`, split {}; model `{}` at step {}\
             {no_retrieval}; retrieval `{}`. Metrics under the hemisphere normalization of the ground truth, {} points: \
             CD (squared distances, mean per cloud, both directions summed), exact EMD (mean matched distance), \
             F-score at 1% and 2% of the box diagonal. Category rows are means over images, the mean row the mean of \
             the categories. Made by `{}` in {:.0} s.\n\n## Table 1: Ours, Rtrv (the retrieved template undeformed), \
             No Rtrv\n\n",
            run.test_shapes,
            run.views_per_shape,
            run.split,
            run.checkpoint.display(),
            run.checkpoint_step,
            run.retrieval.display(),
            self.sparse_points,
            run.command,
            run.seconds,
        ))
    }

    fn dense_section(&self) -> String {
        let dense = &self.results.dense;
        let Some(first) = dense.first() else { return String::new() };
        let sparse_points = self.sparse_points;
        let ours = self.results.table(Table::Table1);
        let sparse = |c: RowCategory| ours.iter().find(|r| r.method == Method::Ours && r.category == c).map(|r| r.cd);
        format!(
            "\n## Dense output\n\nThe model, trained on {sparse_points} points, deforms the template's {} dense samples \
             by the same lattice offsets; CD against the truth's dense samples (first view of each test shape; the \
             {sparse_points}-point column is over all views). F-scores at 1% of the box diagonal.\n\n{}",
            first.points,
            dense_markdown(dense, sparse_points, &sparse)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped report's results.json reads into the typed rows, and writing them back gives
    /// the same JSON: the same keys, strings and numbers.
    #[test]
    fn shipped_results_json_round_trips_through_the_typed_rows() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/synth-small").join(ResultsFile::FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        let typed: ResultsFile = serde_json::from_value(value.clone()).unwrap();
        assert_eq!(serde_json::to_value(&typed).unwrap(), value);
        // The strings became the types they name.
        let ours = typed.rows.iter().find(|r| r.method == Method::Ours && r.category == RowCategory::Mean).unwrap();
        assert_eq!(ours.table, Table::Table1);
        let json_row = value["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["method"] == "Ours" && r["category"] == "mean" && r["table"] == "table1")
            .unwrap();
        assert_eq!(json_row["cd"].as_f64(), Some(ours.cd));
        let methods: std::collections::BTreeSet<&Method> = typed.items.iter().map(|i| &i.method).collect();
        let named: Vec<&Method> = vec![&Method::Ours, &Method::Rtrv, &Method::NoRtrv, &Method::RandomTemplate];
        assert_eq!(methods.into_iter().collect::<Vec<_>>(), named);
        assert_eq!(typed.run.split, Subset::Test);
    }

    /// The tables of the shipped reports, rebuilt from their results.json, read as their
    /// report.md does up to the figures.
    #[test]
    fn shipped_reports_tables_rebuild_from_their_results() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports");
        for folder in
            ["synth-small", "equal-steps/table1-step2000", "equal-steps/table2-step1000", "equal-steps/table3-step1000"]
        {
            let results = ResultsFile::read(root.join(folder).join(ResultsFile::FILE)).unwrap();
            let report = EvalReport {
                results,
                sparse_points: 1024,
                grid: vec![],
                grid_inputs: vec![],
                meshes: vec![],
                training: None,
            };
            let md = std::fs::read_to_string(root.join(folder).join("report.md")).unwrap();
            let shipped = md.split("\n## Figures").next().unwrap();
            assert_eq!(report.tables_markdown().unwrap(), shipped, "{folder}");
        }
    }

    /// The older reports (no dense table, no Table 3 fields) still read.
    #[test]
    fn older_results_files_read_with_their_tables() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/equal-steps");
        for (folder, table, variant) in [
            ("table1-step2000", Table::Table1, None),
            ("table2-step1000", Table::Table2, Some("no skips")),
            ("table3-step1000", Table::Table3, None),
        ] {
            let r = ResultsFile::read(root.join(folder).join(ResultsFile::FILE)).unwrap();
            assert!(!r.table(table).is_empty(), "{folder}: no {table:?} rows");
            if let Some(v) = variant {
                assert!(r.rows.iter().any(|row| row.method == Method::Variant(v.into())), "{folder}: no {v:?}");
            }
        }
    }
}
